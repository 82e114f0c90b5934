"""Linearised pressure-gain analysis of the EHSA model with python-control (issue 6)."""
