"""EHSA workbench: the CasADi model of an electro-hydraulic servo-actuator, its simulation and analysis."""

__version__ = "0.1.0"
