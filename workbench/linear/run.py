"""`linearize_to_folder`: trim, linearise, analyse and sweep, written as a `linearize` result folder.

The public function behind `workbench linearize`; the demo and scripted sweeps call it too.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any


def linearize_to_folder(
    out: Path, *, at: str, sweep: str | None = None, params_file: Path | None = None,
    progress: Any = lambda _message: None,
) -> dict[str, Any]:
    """Analyse the model at `at` (and along `sweep`), write the result folder `out`, return its summary."""
    from workbench.cli.linearize import _model_config, build_summary, write_folder
    from workbench.linear import analysis
    from workbench.linear.spec import parse_at, parse_sweep
    from workbench.model.ehsa import ModelConfig, build_model
    from workbench.model.parameters import FAULT_NAMES, ParameterSet
    from workbench.results import ResultFolder

    op = parse_at(at, tuple(FAULT_NAMES))
    spec = parse_sweep(sweep, tuple(FAULT_NAMES)) if sweep else None
    params = ParameterSet.nominal()
    if params_file is not None:
        params = ParameterSet.from_toml(params_file, base=params)
    model = build_model(ModelConfig())  # the default structure, as `workbench simulate` uses
    point = analysis.analyze_point(model, params, op)
    progress(f"trimmed and linearised at {at}")
    points = []
    if spec is not None:
        progress(f"sweeping {spec.key} over {len(spec.values)} points ...")
        points = analysis.sweep(model, params, op, spec)
    summary = build_summary(point, spec, points)
    summary["dKp_system_dleak"] = analysis.pressure_gain_leak_sensitivity(model, params, op)
    config = {"at": at, "sweep": sweep, "params_file": str(params_file) if params_file else None,
              "model_config": _model_config(model)}
    with ResultFolder(out, command="linearize", config=config, inputs=[params_file] if params_file else []) as rf:
        write_folder(rf, model, point, spec, points, summary)
    return summary
