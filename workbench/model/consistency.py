"""Consistency checks of a parameter set: geometry that cannot be built is refused.

Each parameter is bounded on its own in the table; these checks relate parameters that describe the same part:

- metering port: the area gradient `spool_port_width` of a land cannot exceed the circumference pi d of the
  spool's lands, d = `spool_diameter` (a full annular port is the limit), and the spool's end (control-chamber)
  area `spool_end_area` cannot exceed the lands' cross-section pi d^2 / 4 (a stepped spool has smaller ends);
- piston: the retraction area `piston_area_retract` = A1 - (rod area) must be below `piston_area_extend`;
- seal: the leakage-path width `leak_width` cannot exceed the bore's circumference pi D, D = sqrt(4 A1 / pi)
  (1 % allowance for the rounding of the table's values);
- the leak gap `h_leak` (and `b_h_leak`) must be far below the bore radius (a gap of D/100 is no seal).
"""

from __future__ import annotations

import math

from bench_data.errors import BadInputError

#: Allowance on the seal width against the bore circumference (the table rounds the bore to 0.1 mm).
SEAL_WIDTH_ALLOWANCE = 1.01


def geometry_problems(params) -> list[str]:
    """Every violated relation of the module docstring, as one sentence each (empty: consistent).

    Parameters
    ----------
    params : ParameterSet or mapping
        The parameter values (SI) by name.
    """
    P = params
    problems = []
    d_spool = P["spool_diameter"]
    if P["spool_port_width"] > math.pi * d_spool:
        problems.append(f"spool_port_width {P['spool_port_width'] * 1e3:.3g} mm exceeds the circumference "
                        f"{math.pi * d_spool * 1e3:.3g} mm of the {d_spool * 1e3:.3g} mm spool (spool_diameter)")
    if P["spool_end_area"] > math.pi * d_spool**2 / 4.0:
        problems.append(f"spool_end_area {P['spool_end_area'] * 1e6:.3g} mm^2 exceeds the cross-section "
                        f"{math.pi * d_spool**2 / 4.0 * 1e6:.3g} mm^2 of the {d_spool * 1e3:.3g} mm spool "
                        f"(spool_diameter)")
    if P["piston_area_retract"] >= P["piston_area_extend"]:
        problems.append("piston_area_retract must be below piston_area_extend (the rod has an area)")
    bore = math.sqrt(4.0 * P["piston_area_extend"] / math.pi)
    if P["leak_width"] > SEAL_WIDTH_ALLOWANCE * math.pi * bore:
        problems.append(f"leak_width {P['leak_width'] * 1e3:.4g} mm exceeds the circumference "
                        f"{math.pi * bore * 1e3:.4g} mm of the bore implied by piston_area_extend")
    for name in ("h_leak", "b_h_leak"):
        if name in getattr(P, "names", P) and P[name] >= bore / 100.0:
            problems.append(f"{name} {P[name] * 1e6:.3g} um is not a seal gap for a {bore * 1e3:.3g} mm bore")
    return problems


def require_consistent(params, where: str = "parameters") -> None:
    """Raise `BadInputError` (naming `where`) with the first problem of `geometry_problems`, if any."""
    problems = geometry_problems(params)
    if problems:
        raise BadInputError(where, f"impossible geometry: {problems[0]}")
