"""A small stiff servo-valve + cylinder DAE with the same contract as `workbench.model` (`EHSAModel`).

It exists so the simulation layer can be developed and tested on its own: one actuator, a second-order spool, two
compressible chambers, a PI position loop with a smooth current limit and an implicit (algebraic) leak flow. It is
not the EHSA model and nothing outside `workbench.simulation` and its tests should use it. Numbers are plausible
values for a 345 bar flight-control actuator (plausible estimates, not from the seed).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from bench_data.errors import BadInputError

# name, nominal value (SI), unit. Plausible estimates for a 345 bar primary flight-control actuator.
_PARAMS: tuple[tuple[str, float, str], ...] = (
    ("piston_area_1", 2.0e-3, "m^2"),
    ("piston_area_2", 1.6e-3, "m^2"),
    ("stroke", 0.1, "m"),
    ("dead_volume", 1.0e-4, "m^3"),
    ("bulk_modulus", 1.4e9, "Pa"),  # mineral/PAO oil without air, textbook value
    ("oil_density", 850.0, "kg/m^3"),
    ("rod_mass", 50.0, "kg"),  # rod plus equivalent translating mass of the bench
    ("viscous_friction", 2.0e4, "N s/m"),
    ("coulomb_friction", 300.0, "N"),
    ("spool_bandwidth", 2 * np.pi * 120.0, "rad/s"),
    ("spool_damping", 0.7, "1"),
    ("spool_gain", 0.05, "m/A"),  # 0.5 mm at 10 mA
    ("valve_flow_gain", 0.7 * 0.02 * np.sqrt(2 / 850.0), "m^2/sqrt(Pa kg/m^3)"),  # Cd * w * sqrt(2/rho)
    ("kp", 2.0, "A/m"),  # 10 mA per 5 mm
    ("ki", 4.0, "A/(m s)"),
    ("current_limit", 0.010, "A"),
    ("leak_laminar", 1.0e12, "Pa s/m^3"),
    ("leak_turbulent", 1.0e16, "Pa s^2/m^6"),
    ("leak_fault", 0.0, "1"),  # 0 healthy; multiplies the leak conductance by (1 + 50 * severity)
)


@dataclass(frozen=True)
class ToyParameterSet:
    names: tuple[str, ...]
    values: np.ndarray
    units: tuple[str, ...] = field(default=())

    def replace(self, **changes: float) -> ToyParameterSet:
        values = np.array(self.values, dtype=float)
        for name, value in changes.items():
            if name not in self.names:
                raise BadInputError(f"parameter {name}", "unknown parameter")
            values[self.names.index(name)] = float(value)
        return dataclasses.replace(self, values=values)

    def __getitem__(self, name: str) -> float:
        return float(self.values[self.names.index(name)])


def nominal() -> ToyParameterSet:
    return ToyParameterSet(
        tuple(n for n, _, _ in _PARAMS), np.array([v for _, v, _ in _PARAMS]), tuple(u for _, _, u in _PARAMS)
    )


def _smooth_abs(v, eps):
    return ca.sqrt(v * v + eps * eps)


def _orifice(dp, eps=1e4):
    """sign(dp) * sqrt(|dp|), smoothed below `eps` Pa so the Jacobian stays finite at dp = 0."""
    return dp / ca.sqrt(_smooth_abs(dp, eps))


def _opening(xs, eps=2e-7):
    """max(xs, 0), smooth: a zero-lap spool with a small underlap-like rounding (m)."""
    return 0.5 * (xs + _smooth_abs(xs, eps))


@dataclass(frozen=True)
class ToyModel:
    x: ca.SX
    z: ca.SX
    u: ca.SX
    p: ca.SX
    ode: ca.SX
    alg: ca.SX
    y: ca.SX
    state_names: tuple[str, ...]
    alg_names: tuple[str, ...]
    input_names: tuple[str, ...]
    param_names: tuple[str, ...]
    output_names: tuple[str, ...]
    output_units: tuple[str, ...]
    f_ode: ca.Function
    f_alg: ca.Function
    f_out: ca.Function

    def dae_dict(self) -> dict:
        return {"x": self.x, "z": self.z, "p": ca.vertcat(self.p, self.u), "ode": self.ode, "alg": self.alg}

    def ode_form(self) -> dict:
        """The DAE with z eliminated by a Newton rootfinder (MX expression)."""
        x = ca.MX.sym("x", self.x.numel())
        pu = ca.MX.sym("pu", self.p.numel() + self.u.numel())
        np_ = self.p.numel()
        zs = ca.SX.sym("zs", self.z.numel())
        g = ca.Function("g", [zs, self.x, self.p, self.u], [self.f_alg(self.x, zs, self.u, self.p)])
        rf = ca.rootfinder("leak_rf", "newton", g, {"abstol": 1e-12})
        z = rf(ca.DM.zeros(self.z.numel()), x, pu[:np_], pu[np_:])
        return {"x": x, "p": pu, "ode": self.f_ode(x, z, pu[np_:], pu[:np_])}

    def initial_state(self, params, u0) -> tuple[np.ndarray, np.ndarray]:
        """At rest at the commanded position, chambers balanced so the piston holds the load."""
        pv = np.asarray(params.values if hasattr(params, "values") else params, dtype=float)
        u0 = np.asarray(u0, dtype=float)
        get = dict(zip(self.param_names, pv, strict=True))
        ps, pr, load = u0[1], u0[2], u0[3]
        a1, a2 = get["piston_area_1"], get["piston_area_2"]
        # Hold the load (A1 p1 - A2 p2 = load) with the chamber pressures centred between supply and return.
        p1 = float(np.clip((load + a2 * (ps + pr)) / (a1 + a2), pr, ps))
        p2 = float(np.clip(ps + pr - p1, pr, ps))
        x0 = np.array([0.0, 0.0, u0[0], 0.0, p1, p2, 0.0])
        rf = ca.rootfinder("z0", "newton", ca.Function("g", [self.z, self.x, self.u, self.p], [self.alg]))
        z0 = np.array(rf(0.0, x0, u0, pv)).ravel()
        return x0, z0


def build_model() -> ToyModel:
    names = tuple(n for n, _, _ in _PARAMS)
    p = ca.SX.sym("p", len(names))
    P = {n: p[i] for i, n in enumerate(names)}
    input_names = ("position_command", "supply_pressure", "return_pressure", "load_force", "oil_temperature",
                   "restrictor_area")
    u = ca.SX.sym("u", len(input_names))
    cmd, ps, pr, load, _temp, a_r = (u[i] for i in range(len(input_names)))
    state_names = ("spool_position", "spool_velocity", "rod_position", "rod_velocity", "p1", "p2",
                   "integral_error")
    x = ca.SX.sym("x", len(state_names))
    xs, vs, xr, vr, p1, p2, xi = (x[i] for i in range(len(state_names)))
    z = ca.SX.sym("z", 1)
    q_leak = z[0]

    err = cmd - xr
    i_lim = P["current_limit"]
    current = i_lim * ca.tanh((P["kp"] * err + P["ki"] * xi) / i_lim)
    xs_ref = P["spool_gain"] * current
    kq = P["valve_flow_gain"]
    q1 = kq * (_opening(xs) * _orifice(ps - p1) - _opening(-xs) * _orifice(p1 - pr))
    q2 = kq * (_opening(xs) * _orifice(p2 - pr) - _opening(-xs) * _orifice(ps - p2))
    q_byp = 0.62 * a_r * np.sqrt(2 / 850.0) * _orifice(p1 - p2)
    friction = P["viscous_friction"] * vr + P["coulomb_friction"] * ca.tanh(vr / 1e-3)
    a1, a2 = P["piston_area_1"], P["piston_area_2"]
    v1 = P["dead_volume"] + a1 * (xr + P["stroke"] / 2)
    v2 = P["dead_volume"] + a2 * (P["stroke"] / 2 - xr)
    beta = P["bulk_modulus"]
    w, zeta = P["spool_bandwidth"], P["spool_damping"]
    ode = ca.vertcat(
        vs,
        w * w * (xs_ref - xs) - 2 * zeta * w * vs,
        vr,
        (a1 * p1 - a2 * p2 - load - friction) / P["rod_mass"],
        beta / v1 * (q1 - a1 * vr - q_leak - q_byp),
        beta / v2 * (a2 * vr - q2 + q_leak + q_byp),
        err,
    )
    conduct = 1 + 50 * P["leak_fault"]
    dp = p1 - p2
    alg = ca.vertcat((P["leak_laminar"] * q_leak + P["leak_turbulent"] * q_leak * _smooth_abs(q_leak, 1e-7))
                     / conduct - dp)
    outputs = {
        "position_command": (cmd, "m"), "rod_position": (xr, "m"), "spool_position": (xs, "m"),
        "p1": (p1, "Pa"), "p2": (p2, "Pa"), "delta_p": (dp, "Pa"), "supply_pressure": (ps, "Pa"),
        "return_pressure": (pr, "Pa"), "coil_current_1": (current / 2, "A"), "coil_current_2": (current / 2, "A"),
        "load_force": (load, "N"), "oil_temperature": (_temp, "K"), "bypass_flow": (q_byp, "m^3/s"),
        "leak_flow": (q_leak, "m^3/s"), "friction_force": (friction, "N"), "q1": (q1, "m^3/s"),
        "q2": (q2, "m^3/s"), "chamber_volume_1": (v1, "m^3"), "chamber_volume_2": (v2, "m^3"),
    }
    y = ca.vertcat(*(e for e, _ in outputs.values()))
    return ToyModel(
        x=x, z=z, u=u, p=p, ode=ode, alg=alg, y=y, state_names=state_names, alg_names=("leak_flow",),
        input_names=input_names, param_names=names, output_names=tuple(outputs),
        output_units=tuple(unit for _, unit in outputs.values()),
        f_ode=ca.Function("f_ode", [x, z, u, p], [ode]), f_alg=ca.Function("f_alg", [x, z, u, p], [alg]),
        f_out=ca.Function("f_out", [x, z, u, p], [y]),
    )
