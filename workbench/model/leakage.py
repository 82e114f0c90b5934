"""Internal leakage across the piston seal (seed Eqs. 5-7) and Archard wear of the seal (seed section 3.1).

Eq. 5 is implicit in the leakage flow Q:  p1 - p2 = Rl Q + (Rt1 + Rt2) Q|Q|,
    Rl = 12 mu L / (kc w h^3) + Rp,    Rt_i = rho / (2 [Cd_i(Re) w h]^2),    Cd = 0.22 sqrt(ln(1 + Re))  (Eq. 6)
with the slot Reynolds number Re = rho v D_h / mu, v = Q/(w h), D_h = 2h, so Re = 2 rho |Q| / (mu w). Because
Cd^2 ~ Re ~ |Q| for small Q, Rt*Q|Q| tends to the finite linear term mu Q / (2 * 0.22^2 w h^2): the law is well
defined at Q -> 0 and odd in Q (both directions). Above Re = 5000 (the validity limit the seed quotes) Cd is held
at its Re = 5000 value by a sharp smooth minimum. The model keeps Q as an algebraic variable (IDAS) and
`EHSAModel.ode_form` eliminates it with a CasADi rootfinder; the residual is scaled by Rl so that its derivative
is ~1 in the laminar regime whatever the gap.

Couette flow (Eq. 7): the piston drags the oil in the gap, Q_C = (kc/2) w h (x' - y'). The seed prints L_leak
where the dimensionally equivalent but physical width of the entrained sheet is w_leak; we use w_leak.

Archard wear: the seal loses thickness at the rate dh/dt = (k/H) p_c |x' - y'| (k dimensionless wear
coefficient, H hardness, p_c = p_c0 + kappa |p1 - p2| the contact pressure of a pressure-energised seal),
uniformly over the seal (the seed's hypothesis), so the gap h_leak grows by the same amount. It is a slow state
of the model (`seal_wear`) and, for fleet prognosis over flight hours, the explicit update
`archard_gap_increment(sliding_distance, mean_contact_pressure)`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import casadi as ca

from bench_data.units import LEAK_REFERENCE_DELTA_P, LPM
from workbench.model import fluid
from workbench.model.smooth import sabs, sabs0

Q_EPS = 1.0e-11  # m^3/s (6e-7 L/min): smoothing of |Q| inside Re, far below any flow of interest
CD_CAP_SHARPNESS = 32  # p-norm smooth minimum: < 1e-5 relative effect on Cd^2 below Re = 600 (cap at 5000)


def laminar_resistance(h, mu, P):
    """Rl = 12 mu L / (kc w h^3) + Rp [Pa s/m^3]."""
    return 12.0 * mu * P["leak_length"] / (P["leak_conformity"] * P["leak_width"] * h**3) \
        + P["seal_permeability_resistance"]


def leak_cd_squared(q, mu, rho, P):
    """Cd^2 of Eq. 6 from the flow, with the Re cap: 0.22^2 * softmin(ln(1 + Re), ln(1 + Re_max))."""
    re = 2.0 * rho * sabs(q, Q_EPS) / (mu * P["leak_width"])
    L = ca.log(1.0 + re)
    L_max = ca.log(1.0 + P["leak_cd_reynolds_max"])
    n = CD_CAP_SHARPNESS
    L_eff = L / (1.0 + (L / L_max) ** n) ** (1.0 / n)  # = (L^-n + L_max^-n)^(-1/n), no overflow at L -> 0
    return P["leak_cd_coefficient"] ** 2 * L_eff


def turbulent_term(q, h, mu, rho, P):
    """(Rt1 + Rt2) Q|Q| with Cd1 = Cd2 = Cd(Re) (same inlet and outlet geometry) [Pa]."""
    cd2 = leak_cd_squared(q, mu, rho, P)
    wh = P["leak_width"] * h
    return 2.0 * rho * q * sabs(q, Q_EPS) / (2.0 * cd2 * wh * wh)


def leak_residual(q, dp, h, T, P, q_scale: float = 1.0):
    """Scaled residual of Eq. 5: (Q + (Rt1+Rt2) Q|Q| / Rl - dp / Rl) / q_scale."""
    mu, rho = fluid.dynamic_viscosity(T, P), fluid.density(T, P)
    rl = laminar_resistance(h, mu, P)
    return (q + turbulent_term(q, h, mu, rho, P) / rl - dp / rl) / q_scale


def laminar_guess(dp, h, T, P):
    """dp / Rl: the laminar-only solution, an upper bound of |Q| (Newton converges monotonically from it)."""
    return dp / laminar_resistance(h, fluid.dynamic_viscosity(T, P), P)


def couette_flow(h, v_rel, P):
    """Eq. 7 (with w_leak, see module doc): (kc/2) w h v, positive from chamber 1 to 2 for extension."""
    return 0.5 * P["leak_conformity"] * P["leak_width"] * h * v_rel


def seal_contact_pressure(dp, P):
    return P["seal_contact_pressure_preload"] + P["seal_pressure_energisation"] * sabs0(dp, 1.0e4)


def archard_rate(dp, v_rel, P):
    """dh/dt = (k/H) p_c |v| [m/s]; |v| smoothed as v tanh(v/0.1 mm/s), exactly 0 at rest."""
    return P["archard_wear_coefficient"] / P["seal_hardness"] * seal_contact_pressure(dp, P) \
        * sabs0(v_rel, 1.0e-4)


def archard_gap_increment(sliding_distance: float, contact_pressure: float, params) -> float:
    """Slow-time Archard update: the gap growth [m] after `sliding_distance` [m] of seal travel at the mean
    contact pressure [Pa] (e.g. seal_contact_pressure at the mean |p1 - p2| of a flight)."""
    return params["archard_wear_coefficient"] / params["seal_hardness"] * contact_pressure * sliding_distance


# --- numerical helpers (engineering use: convert between leakage flow and gap) --------------------------------

_SOLVER_CACHE: dict = {}


def _leak_solver():
    """A CasADi rootfinder Q(dp, h, T, p) of Eq. 5, built once (parameters as a vector in ParameterSet order)."""
    if "f" not in _SOLVER_CACHE:
        from workbench.model.parameters import ParameterSet

        names = ParameterSet.nominal().names
        p = ca.SX.sym("p", len(names))
        P = {n: p[i] for i, n in enumerate(names)}
        q, dp, h, T = (ca.SX.sym(s) for s in ("q", "dp", "h", "T"))
        scale = 1.0e-5
        res = leak_residual(q * scale, dp, h, T, P, scale)
        g = ca.Function("g", [q, ca.vertcat(dp, h, T, p)], [res])
        rf = ca.rootfinder("leak", "newton", g, {"abstol": 1e-13, "max_iter": 100})
        guess = laminar_guess(dp, h, T, P) / scale
        args = ca.vertcat(dp, h, T, p)
        _SOLVER_CACHE["f"] = ca.Function("leak_flow", [dp, h, T, p],
                                         [rf(ca.Function("g0", [args], [guess])(args), args) * scale])
    return _SOLVER_CACHE["f"]


def leak_flow(h: float, dp: float, params, temperature: float = 313.15) -> float:
    """Leakage flow [m^3/s] of Eq. 5 through the gap h [m] under the pressure drop dp [Pa] (no Couette term)."""
    return float(_leak_solver()(dp, h, temperature, params.values))


def gap_for_leak_flow(q: float, params, dp: float = LEAK_REFERENCE_DELTA_P, temperature: float = 313.15) -> float:
    """The gap h [m] that leaks q [m^3/s] at dp [Pa] (default: the seed's 270 bar test condition, 40 degC)."""
    from scipy.optimize import brentq

    from bench_data.errors import BadInputError

    lo, hi = 1e-7, 1e-3
    f = lambda h: leak_flow(h, dp, params, temperature) - q  # noqa: E731
    if not f(lo) < 0 < f(hi):
        raise BadInputError("leak flow", f"{q:g} m^3/s at {dp:g} Pa is outside the gaps {lo:g}-{hi:g} m")
    return float(brentq(f, lo, hi, xtol=1e-19, rtol=1e-14))  # ~1e-14 relative in h


def slot_flow(h: float, dp: float, params, temperature: float = 313.15) -> float:
    """The laminar limit (Rp = 0, no turbulent terms): Q = kc w h^3 dp / (12 mu L)."""
    mu = float(fluid.dynamic_viscosity(temperature, params))
    return params["leak_conformity"] * params["leak_width"] * h**3 * dp / (12.0 * mu * params["leak_length"])


# --- the one leakage vocabulary: a seal gap or a flow at a reference pressure ---------------------------------

#: Oil temperature at which a leakage flow is converted when none is in force (40 degC: the seed's rating and
#: ISO 3448 reference temperature of the parameter table).
LEAKAGE_DEFAULT_TEMPERATURE = 313.15  # K


@dataclass(frozen=True)
class LeakageLevel:
    """A leakage level in both spellings, SI: the seal gap `gap` [m] and the flow `flow` [m^3/s] it passes under
    `reference_pressure` [Pa] at `temperature` [K] (the model's Eq. 5, no Couette term). `given` says which one
    the user wrote ("gap" or "flow"); `unit` and `pressure_unit` the units they wrote it in ("" for none), so
    that it is echoed back in them next to the engineering defaults (um, L/min, bar)."""

    gap: float
    flow: float
    reference_pressure: float
    temperature: float
    given: str
    unit: str = ""
    pressure_unit: str = ""

    def describe(self) -> str:
        """The one echo line: "leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C"; a value typed in
        another unit comes first in that unit: "leakage 0.8 gal/min (3.03 L/min) at 270 bar = ..."."""
        typed = self.unit
        flow = _shown(self.flow, "m^3/s", typed if self.given == "flow" else "", "L/min", LPM, ".3g")
        pressure = _shown(self.reference_pressure, "Pa", self.pressure_unit, "bar", 1e5, ".4g")
        gap = "seal gap " + _shown(self.gap, "m", typed if self.given == "gap" else "", "um", 1e-6, ".3g")
        at = f"at {self.temperature - 273.15:.4g} °C"
        flow = f"{flow} at {pressure}"
        return f"leakage {flow} = {gap} {at}" if self.given == "flow" else f"leakage {gap} = {flow} {at}"

    def to_dict(self) -> dict[str, float | str]:
        """Engineering units with the unit in the key (for summaries and --json), and the value as typed
        (`given_value`, `given_unit`) when it was typed in another unit."""
        out: dict[str, float | str] = {"seal_gap_um": self.gap * 1e6, "flow_L_min": self.flow / LPM,
                                       "reference_pressure_bar": self.reference_pressure / 1e5,
                                       "oil_temperature_degC": self.temperature - 273.15, "given": self.given}
        default = "L/min" if self.given == "flow" else "um"
        if self.unit and not _same_unit(self.unit, default):
            from bench_data.units import convert

            si = self.flow if self.given == "flow" else self.gap
            out |= {"given_value": convert(si, "m^3/s" if self.given == "flow" else "m", self.unit),
                    "given_unit": self.unit}
        if self.pressure_unit and not _same_unit(self.pressure_unit, "bar"):
            from bench_data.units import convert

            out |= {"reference_pressure_given": convert(self.reference_pressure, "Pa", self.pressure_unit),
                    "reference_pressure_unit": self.pressure_unit}
        return out


def _same_unit(unit: str, default: str) -> bool:
    from bench_data.units import convert

    try:
        return abs(convert(1.0, unit, default) - 1.0) < 1e-12
    except Exception:  # noqa: BLE001 - pint's errors for a unit of another dimension: not the same
        return False


def _shown(si: float, si_unit: str, typed: str, default: str, factor: float, fmt: str) -> str:
    """`si` in the engineering `default` unit, or first in the `typed` unit with the default in brackets."""
    eng = f"{si / factor:{fmt}} {default}"
    if not typed or _same_unit(typed, default):
        return eng
    from bench_data.units import convert

    return f"{convert(si, si_unit, typed):{fmt}} {typed} ({eng})"


class LeakageSpelling(NamedTuple):
    """A leakage level as read, before conversion (`read_leakage`)."""

    kind: str  # "gap" or "flow"
    value: float  # m or m^3/s
    reference_pressure: float | None  # Pa, None when not stated (270 bar)
    unit: str  # as typed ("" for a bare number)
    pressure_unit: str  # of the stated reference pressure ("" when none)


def read_leakage(text: str | float, where: str = "leakage") -> LeakageSpelling:
    """The spelling of a leakage level, not yet converted: `"gap"` or `"flow"`, its SI value [m or m^3/s], the
    stated reference pressure [Pa] or None, and the units typed. The one reader of the vocabulary, used by
    `parse_leakage` and by the files (DOE factors, fleet levels) whose conversion happens later, with each
    point's parameters.

    Raises
    ------
    BadInputError
        Naming `where`, as `parse_leakage` does for the spelling.
    """
    from bench_data.errors import BadInputError
    from bench_data.units import parse_quantity

    raw = str(text).strip() if not isinstance(text, int | float) or isinstance(text, bool) else text
    value_text, at_text = (raw.split("@", 1) + [""])[:2] if isinstance(raw, str) else (raw, "")
    dp = None
    if str(at_text).strip():
        dp = parse_quantity(at_text.strip(), "Pa", where)
        if not dp > 0:
            raise BadInputError(where, f"the reference pressure must be positive, got {at_text.strip()!r}")
    try:
        value = parse_quantity(value_text, "m", where)
        kind = "gap"
    except BadInputError:
        try:
            value = parse_quantity(value_text, "m^3/s", where)
        except BadInputError:
            raise BadInputError(where, f"{str(value_text).strip()!r} is neither a seal gap (um, mm) nor a flow "
                                       "(L/min, optionally '@ 270 bar')") from None
        kind = "flow"
    if kind == "gap" and dp is not None:
        raise BadInputError(where, "a reference pressure ('@ ...') goes with a flow, not with a seal gap")
    if not value >= 0:
        raise BadInputError(where, f"a leakage cannot be negative, got {str(value_text).strip()!r}")
    from bench_data.units import typed_unit

    return LeakageSpelling(kind, float(value), dp, typed_unit(value_text), typed_unit(str(at_text).strip()))


def leakage_level(kind: str, value: float, params, *, reference_pressure: float | None = None,
                  temperature: float | None = None, where: str = "leakage", unit: str = "",
                  pressure_unit: str = "") -> LeakageLevel:
    """A leakage level from its read spelling (`read_leakage`): `value` a seal gap [m] (`kind` "gap") or a flow
    [m^3/s] ("flow") at `reference_pressure` [Pa, default 270 bar], converted by the model's leak law (Eq. 5)
    with `params` at `temperature` [K, default 40 degC]; `unit` and `pressure_unit` are the units it was typed
    in (echoed by `LeakageLevel.describe`).

    Raises
    ------
    BadInputError
        Naming `where`, for a flow beyond what the seal model passes.
    """
    from bench_data.errors import BadInputError

    temp = LEAKAGE_DEFAULT_TEMPERATURE if temperature is None else float(temperature)
    dp = LEAK_REFERENCE_DELTA_P if reference_pressure is None else float(reference_pressure)
    typed = {"unit": unit, "pressure_unit": pressure_unit}
    if kind == "gap":
        flow = leak_flow(value, dp, params, temp) if value > 0 else 0.0
        return LeakageLevel(value, flow, dp, temp, "gap", **typed)
    if value == 0:
        return LeakageLevel(0.0, 0.0, dp, temp, "flow", **typed)
    try:
        gap = gap_for_leak_flow(value, params, dp, temp)
    except BadInputError:
        top = leak_flow(1e-3, dp, params, temp)
        raise BadInputError(where, f"{value / LPM:.4g} L/min at {dp / 1e5:.4g} bar is beyond the seal model's "
                                   f"range (< {top / LPM:.4g} L/min)") from None
    return LeakageLevel(gap, value, dp, temp, "flow", **typed)


def parse_leakage(text: str | float, params, *, temperature: float | None = None,
                  where: str = "leakage") -> LeakageLevel:
    """A leakage level written as a seal gap ("23.4 um", a bare number is a gap in m) or as a flow at a stated
    or the default reference pressure ("3.03 L/min", "3.03 L/min @ 270 bar"), converted by the model's own leak
    law (Eq. 5, `leak_flow` / `gap_for_leak_flow`) with `params` at `temperature` [K] (default 40 degC).

    Parameters
    ----------
    text
        The level as the user wrote it.
    params
        The ParameterSet whose leak path converts it.
    temperature
        The oil temperature in force [K]; None for `LEAKAGE_DEFAULT_TEMPERATURE`.
    where
        What names the value in an error (a key or an argument).

    Returns
    -------
    LeakageLevel
        Both spellings in SI; `describe()` is the echo line.

    Raises
    ------
    BadInputError
        Naming `where`, for a value that is neither a length nor a flow, a negative level, a reference pressure
        that is not a positive pressure, or a flow beyond what the seal model passes.
    """
    read = read_leakage(text, where)
    return leakage_level(read.kind, read.value, params, reference_pressure=read.reference_pressure,
                         temperature=temperature, where=where, unit=read.unit, pressure_unit=read.pressure_unit)


DETECTION_LEAK_FLOW = 3.03 * LPM  # seed: average detection at 3.03 L/min ...
DETECTION_PRESSURE_DROP = LEAK_REFERENCE_DELTA_P  # ... under a 270 bar pressure drop

__all__ = ["parse_leakage", "read_leakage", "leakage_level", "LeakageLevel", "LeakageSpelling",
           "LEAKAGE_DEFAULT_TEMPERATURE",
           "leak_flow", "gap_for_leak_flow", "slot_flow", "archard_rate", "archard_gap_increment",
           "couette_flow", "leak_residual", "DETECTION_LEAK_FLOW", "DETECTION_PRESSURE_DROP", "LPM"]
