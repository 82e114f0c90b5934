"""Prognostics and health management: features, detection, SVM classification, particle-filter prognosis."""
