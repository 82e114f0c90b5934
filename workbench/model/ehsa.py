"""The EHSA model: one symbolic CasADi DAE assembled from the component functions of this package.

    x' = ode(x, z, u, p),   0 = alg(x, z, u, p),   y = out(x, z, u, p)

- `x`: differential states, SCALED: x_SI = state_scales * x (pressures in 1e7 Pa, spool in 0.1 mm, ...), so one
  absolute tolerance fits every state; `initial_state` returns scaled values and every output is SI.
- `z`: algebraic states, SCALED: the implicit leakage flow of Eq. 5 of each unit (`leak_flow`, 1e-5 m^3/s)
  and, with `spool_inertia=False`, the spool velocity (`spool_velocity`, 0.1 m/s); names in `alg_names`.
- `u`: inputs (SI), always the same 14 in the same order whatever the configuration (unused ones have no effect):
  `INPUT_NAMES`.
- `p`: ALL parameters of `ParameterSet.nominal()` in table order (never baked in).
- `y`: outputs (SI): the `bench_data.channels` names (minus `time`) for EHSA A, internal signals of A, the same
  signals of EHSA B with the prefix `b_` (when `standby=True`), and load/surface signals.

Structure: one EHSA = torque-motor coils (Eq. 1) -> jet pipe (Eq. 2) -> receivers -> spool (Eq. 3) -> four-land
metering -> mode valve -> chambers (Eq. 4) with leakage (Eqs. 5-7), restrictor (bench, unit A only) and by-pass
damping -> rod and cylinder (Eq. 4) -> link (spring-damper) to the load body. The load body is the bench
equivalent mass with the external force input (`load="bench"`) or the surface (inertia, hinge damping, hinge
moment from the aerodynamic inputs; `load="aero"`), with the positions at the actuator horn. With `standby=True`
both units (A and B) drive the same load body; which one is commanded is set by the two solenoid inputs, so the
roles are exchangeable at run time.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal

import casadi as ca
import numpy as np

from bench_data.errors import BadInputError, ComputationError
from workbench.model import actuator, aero, controller, fluid, leakage, modevalve, servovalve
from workbench.model.dae import SymbolicDAE
from workbench.model.parameters import DEFAULT_ESTIMATED, ParameterSet

# ------------------------------------------------------------------------------------------------------------
# Vocabulary
# ------------------------------------------------------------------------------------------------------------

#: (name, SI unit, default value). The default is the nominal bench operating point.
INPUTS: tuple[tuple[str, str, float], ...] = (
    ("position_command", "m", 0.0),
    ("supply_pressure", "Pa", 345e5 + 101325.0),  # absolute: 345 bar gauge (5000 psi)
    ("return_pressure", "Pa", 5e5),  # absolute
    ("load_force", "N", 0.0),  # bench: external force on the rod, positive resists extension
    ("oil_temperature", "K", 313.15),
    ("restrictor_area", "m^2", 0.0),  # bench leakage restrictor across chambers 1-2 of EHSA A; 0 in flight
    ("mode_solenoid_a", "dimensionless", 1.0),  # 1 = energised (active), 0 = by-pass
    ("mode_solenoid_b", "dimensionless", 0.0),
    ("dynamic_pressure", "Pa", 0.0),  # load="aero"
    ("true_airspeed", "m/s", 100.0),  # load="aero": converts the gust velocity to an angle
    ("angle_of_attack", "rad", 0.0),  # load="aero"
    ("gust_velocity", "m/s", 0.0),  # load="aero": vertical gust, e.g. aero.dryden_vertical_gust
    # controller lanes: 1 = healthy, 0 = failed (its driver delivers no voltage: the coil it drives in each unit
    # decays to zero current, the other lane carries on alone with half the torque-motor authority)
    ("lane_1_health", "dimensionless", 1.0),
    ("lane_2_health", "dimensionless", 1.0),
    # airframe attachment motion z(t) of Eq. 4 and its rate (both units hang on the same structure); 0 on the
    # bench, an airframe vibration in flight (workbench.model.airframe)
    ("attachment_displacement", "m", 0.0),
    ("attachment_velocity", "m/s", 0.0),
)
INPUT_NAMES: tuple[str, ...] = tuple(name for name, _, _ in INPUTS)

#: Differential states of one EHSA: (name, scale, SI unit). EHSA B's carry the prefix "b_".
UNIT_STATES: tuple[tuple[str, float, str], ...] = (
    ("i1", 1e-2, "A"), ("i2", 1e-2, "A"),
    ("theta_jp", 1e-3, "rad"), ("omega_jp", 1.0, "rad/s"),
    ("x_spool", 1e-4, "m"), ("v_spool", 0.1, "m/s"),
    ("p1", 1e7, "Pa"), ("p2", 1e7, "Pa"),
    ("x_rod", 1e-2, "m"), ("v_rod", 0.1, "m/s"),
    ("y_cyl", 1e-3, "m"), ("v_cyl", 1e-2, "m/s"),
    ("x_mode", 1e-3, "m"),
    ("i_integral", 1e-3, "A"),
    ("seal_wear", 1e-6, "m"),
)
LOAD_STATES: tuple[tuple[str, float, str], ...] = (("x_load", 1e-2, "m"), ("v_load", 0.1, "m/s"))
Q_SCALE = 1e-5  # m^3/s, scale of the algebraic leakage flows
V_SCALE = 0.1  # m/s, scale of the algebraic spool velocity (spool_inertia=False)
F_SCALE = 1.0  # N, scale of the spool force balance residual (spool_inertia=False)

#: SI units of the outputs of one unit (the same for the b_ copies).
UNIT_OUTPUT_UNITS: dict[str, str] = {
    "rod_position": "m", "rod_position_true": "m", "rod_velocity": "m/s", "spool_position": "m",
    "spool_velocity": "m/s", "p1": "Pa", "p2": "Pa", "delta_p": "Pa", "coil_current_1": "A",
    "coil_current_2": "A", "current_demand": "A", "position_error": "m", "mode_valve_position": "m",
    "rod_lvdt_v1": "V", "rod_lvdt_v2": "V", "bypass_flow": "m^3/s", "leak_flow": "m^3/s",
    "couette_flow": "m^3/s", "damping_flow_1": "m^3/s", "damping_flow_2": "m^3/s", "q1": "m^3/s",
    "q2": "m^3/s", "net_flow_1": "m^3/s", "net_flow_2": "m^3/s", "friction_force": "N", "piston_force": "N",
    "link_force": "N", "chamber_volume_1": "m^3",
    "chamber_volume_2": "m^3", "h_leak": "m", "seal_wear": "m", "wear_rate": "m/s",
    "seal_contact_pressure": "Pa", "jet_pipe_angle": "rad", "nozzle_displacement": "m",
    "control_pressure_difference": "Pa", "torque_motor_torque": "N*m", "flow_force": "N",
    "cylinder_position": "m", "bulk_modulus_1": "Pa", "bulk_modulus_2": "Pa", "spool_lvdt_v1": "V",
    "spool_lvdt_v2": "V", "mode_lvdt_v1": "V", "mode_lvdt_v2": "V",
}
GLOBAL_OUTPUT_UNITS: dict[str, str] = {
    "position_command": "m", "supply_pressure": "Pa", "return_pressure": "Pa", "load_force": "N",
    "oil_temperature": "K", "load_position": "m", "load_velocity": "m/s", "surface_angle": "rad",
    "hinge_moment": "N*m", "oil_density": "kg/m^3", "oil_viscosity": "m^2/s",
}


@dataclass(frozen=True)
class ModelConfig:
    """Structure of the model (one build per structure; parameter values are inputs).

    standby: the two-EHSA active/stand-by arrangement on one load body (EHSA A and B); False = EHSA A alone.
    load: "bench" (equivalent mass + external force input) or "aero" (surface inertia + hinge moment).
    spool_inertia: keep the spool mass of Eq. 3 (a state v_spool). With False the spool velocity becomes an
        algebraic variable solving the force balance without inertia: the spool mass against the receivers'
        damping is a ~1 us time constant (eigenvalue ~ -5e5 1/s) that an L-stable integrator ignores but a
        fixed-step trapezoid rings on; without it the spool is first order with the same static behaviour.
    """

    standby: bool = True
    load: Literal["bench", "aero"] = "bench"
    spool_inertia: bool = True
    #: the inlet check valve in series with the supply lands (`supply.py`): a chamber pushed above supply cannot
    #: return oil into the supply line. Off by default: the blocked-port statics' Newton (statics.py) does not
    #: converge with it from its guess; the flight simulations of the fleet switch it on.
    supply_check_valve: bool = False

    def __post_init__(self) -> None:
        if self.load not in ("bench", "aero"):
            raise BadInputError("load", f"must be 'bench' or 'aero', got {self.load!r}")


class _UnitParams:
    """Parameter accessor for one unit: health parameters (faults, h_leak) carry the unit's prefix."""

    def __init__(self, P: Mapping, prefix: str, health: frozenset[str]):
        self._P, self._prefix, self._health = P, prefix, health

    def __getitem__(self, name: str):
        return self._P[self._prefix + name] if name in self._health else self._P[name]


# ------------------------------------------------------------------------------------------------------------
# One EHSA
# ------------------------------------------------------------------------------------------------------------

def _ehsa_unit(s: Mapping, U: Mapping, P, solenoid, x_load, v_load, restrictor: bool, check_valve: bool = False):
    """Derivatives (SI, by state name), algebraic residuals (by name), outputs and link force of one EHSA.
    `s` holds the SI values of the unit's states and algebraic variables (leak_flow, and v_spool when the
    spool inertia is neglected)."""
    T, ps, pr = U["oil_temperature"], U["supply_pressure"], U["return_pressure"]
    rho, nu = fluid.density(T, P), fluid.kinematic_viscosity(T, P)
    p1, p2 = s["p1"], s["p2"]
    x_rel, v_rel = s["x_rod"] - s["y_cyl"], s["v_rod"] - s["v_cyl"]
    active = modevalve.active_fraction(s["x_mode"], P)

    # controller, lanes and first stage (Eqs. 1-2)
    lvdt_v1, lvdt_v2, x_meas = controller.rod_lvdt(x_rel, P)
    i_dem, d_int, err = controller.pi_controller(U["position_command"], x_meas, s["i_integral"], solenoid, P)
    v1_coil, v2_coil = controller.lane_voltages(i_dem, U["lane_1_health"], U["lane_2_health"], P)
    di1, di2 = servovalve.coil_derivatives(v1_coil, v2_coil, s["i1"], s["i2"], P)
    torque = servovalve.torque_motor_torque(s["i1"], s["i2"], s["theta_jp"], P)
    y_n = servovalve.nozzle_displacement(s["theta_jp"], P)
    f_fb = servovalve.feedback_spring_force(s["x_spool"], y_n, P)
    d_omega = servovalve.jet_pipe_acceleration(torque, s["theta_jp"], s["omega_jp"], f_fb, P)

    # second stage (Eq. 3) through the mode valve
    dp_ctrl = servovalve.control_pressure_difference(y_n, s["v_spool"], ps, pr, rho, P)
    q1_sv, q2_sv, f_flow = servovalve.metering_flows(s["x_spool"], ps, pr, p1, p2, rho, nu, P, check_valve)
    q1, q2, f_flow = active * q1_sv, active * q2_sv, active * f_flow
    f_spool = servovalve.spool_force(dp_ctrl, f_fb, s["x_spool"], s["v_spool"], f_flow, P)

    # leakage (Eqs. 5-7), wear, by-pass, restrictor
    h = P["h_leak"] + s["seal_wear"]
    q_leak = s["leak_flow"]
    algs = {"leak_flow": leakage.leak_residual(q_leak, p1 - p2, h, T, P, Q_SCALE),
            "spool_velocity": f_spool / F_SCALE}
    q_c = leakage.couette_flow(h, v_rel, P)
    q_d1, q_d2 = modevalve.bypass_flows(active, p1, p2, pr, rho, P)
    q_restr = modevalve.efflux(P["restrictor_cd"], U["restrictor_area"], p1 - p2, rho) if restrictor else 0.0

    # chambers and mechanics (Eq. 4)
    v1, v2 = actuator.chamber_volumes(x_rel, P)
    a1, a2 = P["piston_area_extend"], P["piston_area_retract"]
    cross = q_leak + q_c + q_restr  # 1 -> 2
    net1, net2 = q1 - cross - q_d1, q2 + cross - q_d2  # into each chamber through its ports and paths
    dp1, dp2 = actuator.pressure_derivatives(p1, p2, T, v1, v2, net1 - a1 * v_rel, net2 + a2 * v_rel, P)
    f_link = P["link_stiffness"] * (x_load - s["x_rod"]) + P["link_damping"] * (v_load - s["v_rod"])
    a_rod, a_cyl, f_fr, f_piston = actuator.mechanics(p1, p2, s["x_rod"], s["v_rod"], s["y_cyl"], s["v_cyl"],
                                                      f_link, P, U["attachment_displacement"],
                                                      U["attachment_velocity"])
    wear_rate = leakage.archard_rate(p1 - p2, v_rel, P)

    deriv = {
        "i1": di1, "i2": di2, "theta_jp": s["omega_jp"], "omega_jp": d_omega, "x_spool": s["v_spool"],
        "v_spool": f_spool / P["spool_mass"],  # unused (no such state) when the spool inertia is neglected
        "p1": dp1, "p2": dp2, "x_rod": s["v_rod"], "v_rod": a_rod, "y_cyl": s["v_cyl"],
        "v_cyl": a_cyl, "x_mode": modevalve.mode_valve_rate(s["x_mode"], solenoid, P), "i_integral": d_int,
        "seal_wear": wear_rate,
    }
    out = {
        "rod_position": x_meas, "rod_position_true": x_rel, "rod_velocity": v_rel,
        "spool_position": s["x_spool"], "spool_velocity": s["v_spool"], "p1": p1, "p2": p2, "delta_p": p1 - p2,
        "coil_current_1": s["i1"], "coil_current_2": s["i2"], "current_demand": i_dem, "position_error": err,
        "mode_valve_position": s["x_mode"], "rod_lvdt_v1": lvdt_v1, "rod_lvdt_v2": lvdt_v2,
        "bypass_flow": q_restr, "leak_flow": q_leak, "couette_flow": q_c, "damping_flow_1": q_d1,
        "damping_flow_2": q_d2, "q1": q1, "q2": q2, "net_flow_1": net1,
        "net_flow_2": net2, "friction_force": f_fr, "piston_force": f_piston,
        "link_force": f_link, "chamber_volume_1": v1, "chamber_volume_2": v2, "h_leak": h,
        "seal_wear": s["seal_wear"], "wear_rate": wear_rate,
        "seal_contact_pressure": leakage.seal_contact_pressure(p1 - p2, P), "jet_pipe_angle": s["theta_jp"],
        "nozzle_displacement": y_n, "control_pressure_difference": dp_ctrl, "torque_motor_torque": torque,
        "flow_force": f_flow, "cylinder_position": s["y_cyl"],
        "bulk_modulus_1": fluid.bulk_modulus(p1, T, P), "bulk_modulus_2": fluid.bulk_modulus(p2, T, P),
    }
    # the monitoring LVDTs' secondaries (internal signals; the bench records only the rod LVDT's)
    (out["spool_lvdt_v1"], out["spool_lvdt_v2"], _), (out["mode_lvdt_v1"], out["mode_lvdt_v2"], _) = (
        controller.spool_lvdt(s["x_spool"], P), controller.mode_valve_lvdt(s["x_mode"], P))
    if not restrictor:
        del out["bypass_flow"]
    return deriv, algs, out, f_link


def _load_body(config: ModelConfig, s: Mapping, U: Mapping, P, f_links):
    """Acceleration of the load body and its outputs. Positions are at the actuator horn."""
    if config.load == "bench":
        mass, damping, f_ext = P["bench_mass"], P["bench_damping"], -U["load_force"]
        moment, angle = 0.0, 0.0
    else:
        r = P["horn_radius"]
        angle = s["x_load"] / r
        moment = aero.hinge_moment(U["dynamic_pressure"], U["true_airspeed"], U["angle_of_attack"],
                                   U["gust_velocity"], angle, P)
        mass, damping, f_ext = P["surface_inertia"] / r**2, P["surface_damping"] / r**2, moment / r
    accel = (f_ext - damping * s["v_load"] - sum(f_links)) / mass
    out = {"load_force": -f_ext, "load_position": s["x_load"], "load_velocity": s["v_load"],
           "surface_angle": angle, "hinge_moment": moment}
    return accel, out


# ------------------------------------------------------------------------------------------------------------
# The model object
# ------------------------------------------------------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class EHSAModel(SymbolicDAE):
    """The built model. See the module docstring for the meaning and layout of x, z, u, p, y.
    (Identity semantics: comparing CasADi expressions element-wise would be symbolic, not boolean.)"""

    config: ModelConfig
    param_names: tuple[str, ...]
    state_units: tuple[str, ...]
    state_scales: np.ndarray
    output_units: dict[str, str]
    f_ode: ca.Function
    f_alg: ca.Function
    f_out: ca.Function
    #: Build state the solvers below need: the commanded units with their solenoid input, each unit's measured
    #: rod position (the controller's feedback) and the laminar first guess of the leak flows z.
    commanded: tuple[tuple[str, ca.SX], ...] = ()
    x_meas: Mapping[str, ca.SX] = field(default_factory=dict, repr=False)
    z_guess: ca.SX = field(default_factory=lambda: ca.SX(0, 1), repr=False)
    default_estimated: tuple[str, ...] = DEFAULT_ESTIMATED
    #: Functions derived on first use (ODE forms, rootfinders); read by this class only.
    _memo: dict = field(default_factory=dict, repr=False, compare=False)

    def __reduce__(self):
        """Pickle as "rebuild this structure" (dask workers, process pools): the symbolic graph is rebuilt
        (and cached) on the receiving side instead of serialising SX expressions."""
        return (build_model, (self.config,))

    # --- indices and vectors ------------------------------------------------------------------------------
    def state_index(self, name: str) -> int:
        return _index(self.state_names, name, "state")

    def output_index(self, name: str) -> int:
        return _index(self.output_names, name, "output")

    def input_index(self, name: str) -> int:
        return _index(self.input_names, name, "input")

    def inputs(self, values: Mapping[str, float] | None = None, /, **kwargs: float) -> np.ndarray:
        """The input vector (SI) with defaults from `INPUTS` and the given names replaced."""
        u = np.array([default for _, _, default in INPUTS], dtype=float)
        for name, value in {**(values or {}), **kwargs}.items():
            u[self.input_index(name)] = float(value)
        return u

    def to_si(self, x: np.ndarray) -> np.ndarray:
        """Scaled states (n_x,) or (n_x, n_t) -> SI."""
        x = np.asarray(x, dtype=float)
        return x * (self.state_scales if x.ndim == 1 else self.state_scales[:, None])

    @property
    def integrator_state_scale(self) -> dict[str, float]:
        """Typical magnitude of each state as an integrator sees it: 1, the states being scaled already (for
        `identification.params.CalibratableModel`)."""
        return dict.fromkeys(self.state_names, 1.0)

    def outputs(self, x, z, u, params) -> dict[str, float]:
        """Outputs at one point as {name: SI value} (convenience for tests and tools)."""
        y = np.asarray(self.f_out(x, z, u, _pvec(params))).ravel()
        return dict(zip(self.output_names, y.tolist(), strict=True))

    # --- integrator forms ---------------------------------------------------------------------------------
    def dae_dict(self) -> dict[str, ca.SX]:
        """{"x", "z", "p", "ode", "alg"} for casadi.integrator ("idas", "collocation"): the integrator's
        parameter vector is p_integrator = vertcat(p, u) (parameters first, then the inputs held constant over
        each integrator call)."""
        return {"x": self.x, "z": self.z, "p": ca.vertcat(self.p, self.u), "ode": self.ode, "alg": self.alg}

    def ode_form(self, newton_steps: int | None = None) -> dict:
        """An equivalent ODE {"x", "p", "ode"} with z eliminated, for CVODES, the fixed-step integrators and
        scipy solve_ivp; p_integrator = vertcat(p, u) as in `dae_dict`. Both forms are differentiable.

        newton_steps=None: z by a CasADi Newton rootfinder to 1e-12 (MX expressions; derivatives through the
        implicit-function theorem). newton_steps=k: k Newton iterations unrolled into the SX graph from the
        laminar solution of Eq. 5 (an upper bound of |Q|; the residual is convex in Q, so Newton converges
        monotonically and 6-8 steps reach machine precision over the envelope, see tests). SX is ~2x faster
        under CVODES and can be code-generated."""
        key = ("ode_form", newton_steps)
        if key not in self._memo:
            if newton_steps is None:
                x = ca.MX.sym("x", self.x.numel())
                pu = ca.MX.sym("pu", self.p.numel() + self.u.numel())
                n_p = self.p.numel()
                ode = self.f_ode(x, self.solve_alg_mx(x, pu), pu[n_p:], pu[:n_p])
                self._memo[key] = {"x": x, "p": pu, "ode": ode}
            else:
                z_star = self.solve_alg_unrolled(newton_steps)
                self._memo[key] = {"x": self.x, "p": ca.vertcat(self.p, self.u),
                                    "ode": ca.substitute(self.ode, self.z, z_star)}
        return dict(self._memo[key])

    def solve_alg_unrolled(self, newton_steps: int = 8) -> ca.SX:
        """z(x, u, p) as an SX expression: `newton_steps` Newton iterations from the laminar guess."""
        step = ca.Function("newton_step", [self.z, self.x, self.u, self.p],
                           [self.z - ca.solve(ca.jacobian(self.alg, self.z), self.alg)])
        z = self.z_guess
        for _ in range(int(newton_steps)):
            z = step(z, self.x, self.u, self.p)
        return z

    def solve_alg_mx(self, x: ca.MX, pu: ca.MX) -> ca.MX:
        """z(x, p, u) by the rootfinder (MX expression), p_integrator layout."""
        if "rootfinder" not in self._memo:
            zs = self.z
            pu_s = ca.vertcat(self.x, self.p, self.u)
            g = ca.Function("leak_residual", [zs, pu_s], [self.alg])
            rf = ca.rootfinder("leak_rf", "newton", g, {"abstol": 1e-12, "max_iter": 50})
            guess = ca.Function("leak_guess", [pu_s], [self.z_guess])
            self._memo["rootfinder"] = (rf, guess)
        rf, guess = self._memo["rootfinder"]
        n_p = self.p.numel()
        args = ca.vertcat(x, pu[:n_p], pu[n_p:])
        return rf(guess(args), args)

    # --- consistent initial state -------------------------------------------------------------------------
    def initial_state(self, params: ParameterSet | np.ndarray,
                      u0: Mapping[str, float] | np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """A consistent steady state (x0 scaled, z0 scaled) for constant inputs u0 (default `inputs()`): every
        derivative zero, the commanded unit's rod where its LVDT reads the command (the integrator holds the
        current the load needs), the uncommanded unit's integrator at 0, no wear accumulated yet
        (seal_wear = 0), spool near null.

        Newton from an engineering guess first; if that fails (large faults, worn seals, extreme loads), a
        continuation from the nominal unit at the default inputs, moving parameters and inputs together to the
        target in adaptive steps. Raises ComputationError if neither converges."""
        pv = _pvec(params)
        u = self.inputs(u0) if u0 is None or isinstance(u0, Mapping) else np.asarray(u0, dtype=float)
        if u.shape != (len(self.input_names),):
            raise BadInputError("u0", f"expected {len(self.input_names)} inputs, got shape {u.shape}")
        target = np.concatenate([u, pv])
        w = self._newton(np.concatenate(self._steady_guess(pv, u)), target)
        if w is None:
            w = self._continuation(target)
        nx = self.x.numel()
        return w[:nx], w[nx:]

    def _newton(self, w0: np.ndarray, up: np.ndarray) -> np.ndarray | None:
        """Steady-state Newton; None if it does not reach max|residual| < 1e-8 (scaled units)."""
        w = np.asarray(self._steady_solver()(w0, up)).ravel()
        if not np.all(np.isfinite(w)):
            return None
        res = np.asarray(self._memo["steady_res"](w, up)).ravel()
        return w if np.max(np.abs(res)) < 1e-8 else None

    def _continuation(self, target: np.ndarray) -> np.ndarray:
        start = np.concatenate([self.inputs(), ParameterSet.nominal().values])
        nu = len(self.input_names)
        # the solenoids decide which unit the loop closes on: take them from the target at once
        start[: nu][[self.input_index("mode_solenoid_a"), self.input_index("mode_solenoid_b")]] = \
            target[[self.input_index("mode_solenoid_a"), self.input_index("mode_solenoid_b")]]
        w = self._newton(np.concatenate(self._steady_guess(start[nu:], start[:nu])), start)
        lam, step = 0.0, 0.25
        while w is not None and lam < 1.0:
            trial = min(1.0, lam + step)
            w_new = self._newton(w, start + trial * (target - start))
            if w_new is not None:
                lam, w, step = trial, w_new, min(0.5, 2.0 * step)
            elif step > 1e-3:
                step *= 0.5
            else:
                w = None
        if w is None:
            hint = ""
            if max(target[self.input_index("mode_solenoid_a")], target[self.input_index("mode_solenoid_b")]
                   if self.config.standby else 0.0) < 0.5:
                hint = "; no unit is commanded, so only a load balance (aero hinge stiffness) can fix the position"
            raise ComputationError("initial_state: no steady state found for these parameters and inputs "
                                   f"(continuation stopped at {lam:.3f} of the way from the nominal unit{hint})")
        return w

    def _steady_solver(self) -> ca.Function:
        if "steady" not in self._memo:
            nx = self.x.numel()
            w = ca.vertcat(self.x, self.z)
            up = ca.vertcat(self.u, self.p)
            rows = [self.ode[i] for i in range(nx)]
            for unit, sol in self.commanded:
                k = self.state_index(unit + "i_integral")
                # the integrator state is fixed by the loop condition, not by d(integral)/dt = 0, which with a
                # dead-band holds on a whole interval; wear is fixed at zero accumulated wear
                err = (self.u[self.input_index("position_command")] - self.x_meas[unit]) / 1e-3
                rows[k] = sol * err + (1.0 - sol) * self.x[k]
                rows[self.state_index(unit + "seal_wear")] = self.x[self.state_index(unit + "seal_wear")]
            res = ca.vertcat(*rows, self.alg)
            g = ca.Function("steady_res", [w, up], [res])
            self._memo["steady_res"] = g
            self._memo["steady"] = ca.rootfinder("steady", "newton", g, {"abstol": 1e-10, "max_iter": 100,
                                                                         "show_eval_warnings": False,
                                                                         "error_on_fail": False})
        return self._memo["steady"]

    def _steady_guess(self, pv: np.ndarray, u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        P = dict(zip(self.param_names, pv, strict=True))
        U = dict(zip(self.input_names, u, strict=True))
        x = np.zeros(self.x.numel())
        ps, pr = U["supply_pressure"], U["return_pressure"]
        a1, a2 = P["piston_area_extend"], P["piston_area_retract"]
        force = U["load_force"] if self.config.load == "bench" else 0.0
        z_att = U["attachment_displacement"]
        x_rod = U["position_command"] + z_att - force / P["attachment_stiffness"]
        x_load = x_rod - force / P["link_stiffness"]
        for unit, _ in self.commanded:
            sol = U["mode_solenoid_a" if unit == "" else "mode_solenoid_b"]
            if sol > 0.5:
                # p1 A1 - p2 A2 = F with p1 + p2 = ps + pr (a symmetric bridge near null)
                p1 = (force + (ps + pr) * a2) / (a1 + a2)
                p2 = ps + pr - p1
                values = {"p1": p1, "p2": p2, "x_rod": x_rod, "y_cyl": z_att - force / P["attachment_stiffness"]}
            else:
                values = {"p1": pr, "p2": pr, "x_rod": x_load}
            values["x_mode"] = sol * P["mode_valve_stroke"]
            for name, v in values.items():
                k = self.state_index(unit + name)
                x[k] = v / self.state_scales[k]
        x[self.state_index("x_load")] = x_load / self.state_scales[self.state_index("x_load")]
        return x, np.zeros(self.z.numel())


def _index(names: tuple[str, ...], name: str, kind: str) -> int:
    try:
        return names.index(name)
    except ValueError:
        raise BadInputError(name, f"unknown {kind} (known: {', '.join(names)})") from None


def _pvec(params: ParameterSet | np.ndarray) -> np.ndarray:
    return params.values if isinstance(params, ParameterSet) else np.asarray(params, dtype=float)


# ------------------------------------------------------------------------------------------------------------
# Assembly
# ------------------------------------------------------------------------------------------------------------

@functools.cache
def build_model(config: ModelConfig = ModelConfig()) -> EHSAModel:  # noqa: B008 (frozen, hashable default)
    """Assemble the DAE for one structure (cached: one build per ModelConfig)."""
    nominal = ParameterSet.nominal()
    p = ca.SX.sym("p", len(nominal))
    P_all = {name: p[i] for i, name in enumerate(nominal.names)}
    u = ca.SX.sym("u", len(INPUT_NAMES))
    U = {name: u[i] for i, name in enumerate(INPUT_NAMES)}
    health = frozenset(n for n in nominal.names if n.startswith("fault_") or n == "h_leak")

    units = [("", U["mode_solenoid_a"])] + ([("b_", U["mode_solenoid_b"])] if config.standby else [])
    unit_states = [st for st in UNIT_STATES if config.spool_inertia or st[0] != "v_spool"]
    unit_algs = [("leak_flow", Q_SCALE)] + ([] if config.spool_inertia else [("spool_velocity", V_SCALE)])
    state_spec = [(prefix + n, sc, un) for prefix, _ in units for n, sc, un in unit_states] + list(LOAD_STATES)
    names = tuple(n for n, _, _ in state_spec)
    scales = np.array([sc for _, sc, _ in state_spec])
    x = ca.SX.sym("x", len(names))
    S = {n: x[i] * scales[i] for i, n in enumerate(names)}  # SI values of the states
    alg_names = tuple(prefix + n for prefix, _ in units for n, _ in unit_algs)
    z = ca.SX.sym("z", len(alg_names))
    Z = {n: z[i] * sc for i, (n, sc) in enumerate((prefix + n, sc) for prefix, _ in units for n, sc in unit_algs)}

    deriv: dict[str, ca.SX] = {}
    algs, outputs, links, x_meas, z_guess = [], {}, [], {}, []
    for prefix, solenoid in units:
        P = _UnitParams(P_all, prefix, health)
        s = {n: S[prefix + n] for n, _, _ in unit_states} | {"leak_flow": Z[prefix + "leak_flow"]}
        s["v_spool"] = S[prefix + "v_spool"] if config.spool_inertia else Z[prefix + "spool_velocity"]
        d, res, out, f_link = _ehsa_unit(s, U, P, solenoid, S["x_load"], S["v_load"], prefix == "",
                                         config.supply_check_valve)
        deriv.update({prefix + n: v for n, v in d.items()})
        outputs.update({prefix + n: v for n, v in out.items()})
        links.append(f_link)
        x_meas[prefix] = out["rod_position"]
        for n, _ in unit_algs:
            algs.append(res[n])
        h = P["h_leak"] + s["seal_wear"]
        z_guess.append(leakage.laminar_guess(s["p1"] - s["p2"], h, U["oil_temperature"], P) / Q_SCALE)
        if not config.spool_inertia:
            # one Newton step from v = 0 on the (nearly linear, damping-dominated) spool force balance
            zv = z[alg_names.index(prefix + "spool_velocity")]
            r0 = ca.substitute(res["spool_velocity"], zv, 0.0)
            slope = ca.substitute(ca.jacobian(res["spool_velocity"], zv), zv, 0.0)
            z_guess.append(-r0 / slope)
    a_load, load_out = _load_body(config, S, U, P_all, links)
    deriv.update({"x_load": S["v_load"], "v_load": a_load})

    T = U["oil_temperature"]
    glob = {"position_command": U["position_command"], "supply_pressure": U["supply_pressure"],
            "return_pressure": U["return_pressure"], **load_out, "oil_temperature": T,
            "oil_density": fluid.density(T, P_all), "oil_viscosity": fluid.kinematic_viscosity(T, P_all)}
    out_names = tuple(glob) + tuple(outputs)
    out_units = {**{n: GLOBAL_OUTPUT_UNITS[n] for n in glob},
                 **{n: UNIT_OUTPUT_UNITS[n.removeprefix("b_")] for n in outputs}}
    y = ca.vertcat(*glob.values(), *outputs.values())
    ode = ca.vertcat(*[deriv[n] / scales[i] for i, n in enumerate(names)])  # d(scaled x)/dt
    alg = ca.vertcat(*algs)
    args = [x, z, u, p]
    arg_names = ["x", "z", "u", "p"]
    model = EHSAModel(
        config=config, x=x, z=z, u=u, p=p, ode=ode, alg=alg, y=y, state_names=names,
        alg_names=alg_names, input_names=INPUT_NAMES,
        param_names=nominal.names, output_names=out_names, state_units=tuple(un for _, _, un in state_spec),
        state_scales=scales, output_units=out_units,
        f_ode=ca.Function("f_ode", args, [ode], arg_names, ["ode"]),
        f_alg=ca.Function("f_alg", args, [alg], arg_names, ["alg"]),
        f_out=ca.Function("f_out", args, [y], arg_names, ["y"]),
        commanded=tuple(units), x_meas=dict(x_meas), z_guess=ca.vertcat(*z_guess),
    )
    return model


@functools.cache
def default_model() -> EHSAModel:
    """The full two-actuator EHSA model with the default configuration (built once per process)."""
    return build_model(ModelConfig())
