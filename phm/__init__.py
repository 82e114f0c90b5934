"""Prognostics and health management: features, detection, SVM classification, particle-filter prognosis.

The modules are imported by name (`phm.prognosis`, `phm.metrics`, `phm.prognose`, ...), so that `import phm`
stays light; this package itself exports nothing.
"""

__all__: list[str] = []
