"""The linear analysis of one operating point, sweeps over operating points, and the seed's leakage feature.

At each point: trim, valve coefficients (Kq, Kc, Kp), the system pressure gain with the rod blocked (leakage
included), the hydraulic mode (omega_h, zeta_h, stiffness), closed-loop poles and zeros, gain and phase
margins and the -3 dB bandwidth (python-control's `stability_margins`, `bandwidth`, `poles`, `zeros`), and the
leakage feature f_HALeak = RMS(spool position) / RMS(delta p) of the seed's Table 1 evaluated on the linear
model for a slow command (the seed computes it only below a rod-speed threshold).

Why the feature rises with leakage: under a load the chambers must hold delta_p = F / A whatever the leak, so
the valve has to pass the leak flow at that pressure and the loop opens the spool by about Q_leak / Kq; the
spool RMS grows with the leak while the delta-p RMS stays put (seed sec. 4.1). The pressure gain with the rod
blocked, Kq / (Kc + C_leak), falls as the leak conductance C_leak grows.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import control as ct
import numpy as np

from bench_data.errors import ComputationError
from workbench.linear import roles, transfer
from workbench.linear.linearize import state_scales
from workbench.linear.spec import LPM, OperatingPoint, SweepSpec
from workbench.linear.trim import TrimPoint, leak_flow_at_reference, trim
from workbench.linear.valve import hydraulic_mode, valve_coefficients

# The feature's slow command: a 0.5 mm, 0.2 Hz sine (peak rod speed ~0.6 mm/s), below any plausible low-speed
# threshold of the seed's feature (the seed gives no number; plausible estimate).
FEATURE_AMPLITUDE = 0.5e-3  # m
FEATURE_FREQUENCY = 0.2  # Hz


#: the transfer functions every point carries (name -> builder), see `workbench.linear.transfer`
SYSTEMS = {
    "closed_loop": transfer.closed_loop,
    "loop": transfer.loop_transfer,
    "spool_to_delta_p_blocked": transfer.spool_to_delta_p_blocked,
    "spool_to_rod_velocity": transfer.spool_to_rod_velocity,
    "current_to_spool": transfer.current_to_spool,
    "load_compliance": transfer.load_compliance,
}


@dataclass(frozen=True)
class PointSummary:
    """Headline numbers of one operating point (SI unless the name says otherwise); serialises to JSON."""

    operating_point: dict  # SI, see resolved_operating_point
    Kq: float  # m^2/s
    Kc: float  # m^3/(s Pa)
    Kp: float  # Pa/m, valve pressure sensitivity Kq/Kc
    Kp_system: float  # Pa/m, DC gain spool -> delta p with the rod blocked (leakage included)
    omega_h: float  # rad/s, natural frequency of the lowest oscillatory pole pair of spool -> rod velocity
    zeta_h: float  # damping ratio of that same pole pair
    omega_mode: float  # rad/s, the same as omega_h (the name earlier folders used)
    omega_h_rigid: float  # rad/s, Merritt's rigid-link formula sqrt(K_h / m), labelled as such
    hydraulic_stiffness: float  # N/m
    moving_mass: float  # kg
    gain_margin_db: float  # math.inf without a phase crossover
    phase_margin_deg: float  # math.inf without a gain crossover
    phase_crossover_hz: float | None  # where the loop phase is -180 deg (gain margin read there)
    gain_crossover_hz: float | None  # where |L| = 1 (phase margin read there)
    bandwidth_hz: float | None  # -3 dB of command -> rod position
    leak_feature: float  # m/Pa, f_HALeak = RMS(x_spool)/RMS(delta p) at low speed
    spool_gain: float  # m/A, DC gain coil current (each coil) -> spool position, rod held
    spool_bandwidth_hz: float  # -3 dB of coil current -> spool position
    min_dynamic_stiffness: float  # N/m, the dip of |load force / rod position| over frequency (closed loop)
    min_dynamic_stiffness_hz: float  # Hz, where it dips
    spool_position: float  # m at trim
    delta_p: float  # Pa at trim
    load_force: float  # N
    stall_force: float  # N
    seal_gap: float | None  # m
    closed_loop_poles: list  # [[re, im], ...] rad/s
    closed_loop_zeros: list
    trim_residual: float
    frozen_states: list
    notes: list = field(default_factory=list)


@dataclass(frozen=True)
class PointAnalysis:
    summary: PointSummary
    trim: TrimPoint
    systems: dict  # name -> control.StateSpace


def _finite_or_none(value: float, transform=lambda v: v) -> float | None:
    return float(transform(value)) if value is not None and np.isfinite(value) and value > 0 else None


#: frequency grid (rad/s) of the margins: 0.01 Hz to 16 kHz; python-control interpolates the response with splines,
#: which places the crossovers to ~1e-7 relative on this grid (checked against a direct evaluation in the tests)
MARGIN_OMEGA = np.logspace(-1.2, 5.0, 1500)
STIFFNESS_OMEGA = np.logspace(-1.0, 4.0, 1000)  # rad/s, where the dynamic stiffness is searched for its dip


def margins(loop: ct.StateSpace, omega: np.ndarray = MARGIN_OMEGA) -> dict[str, float | None]:
    """Gain and phase margins and their frequencies: python-control's `stability_margins` on the loop's
    frequency response (its 'frd' method; the polynomial method loses all accuracy on a 30-state loop whose
    poles span seven decades). A margin without a crossover is infinite (`math.inf`), its frequency None."""
    gm, pm, _, wpc, wgc, _ = ct.stability_margins(ct.frequency_response(loop, omega), method="frd")
    return {
        "gain_margin_db": 20.0 * math.log10(gm) if np.isfinite(gm) and gm > 0 else math.inf,
        "phase_margin_deg": float(pm) if np.isfinite(pm) else math.inf,
        "phase_crossover_hz": _finite_or_none(wpc, lambda v: v / (2 * math.pi)),
        "gain_crossover_hz": _finite_or_none(wgc, lambda v: v / (2 * math.pi)),
    }


def bandwidth_rad_s(sys: ct.StateSpace, omega: np.ndarray = MARGIN_OMEGA) -> float:
    """-3 dB bandwidth (rad/s): python-control's `bandwidth`, or where its bracketing fails (a resonance inside
    the first decade it scans), the first -3 dB crossing of python-control's frequency response on `omega`,
    interpolated in log-frequency."""
    try:
        return float(ct.bandwidth(sys))
    except ValueError:
        mag = np.abs(np.ravel(ct.frequency_response(sys, omega).complex))
        drop = 20 * np.log10(mag / abs(float(np.real(ct.dcgain(sys))))) + 3.0103
        below = np.flatnonzero(drop < 0)
        if below.size == 0 or below[0] == 0:
            return math.inf
        k = below[0]
        frac = drop[k - 1] / (drop[k - 1] - drop[k])
        return float(np.exp(np.log(omega[k - 1]) + frac * (np.log(omega[k]) - np.log(omega[k - 1]))))


def balanced(sys: ct.StateSpace) -> ct.StateSpace:
    """A diagonally similar copy with rows and columns of A balanced (LAPACK gebal via scipy): the SI matrices
    span twenty decades, and transmission zeros computed from them drift (a spurious right-half-plane zero
    appears in the unbalanced 25-state loop); poles and zeros are invariant under the scaling."""
    from scipy.linalg import matrix_balance

    A = np.asarray(sys.A)
    _, (scale, _) = matrix_balance(A, permute=False, separate=True)
    return ct.ss(A * (1.0 / scale)[:, None] * scale[None, :], np.asarray(sys.B) / scale[:, None],
                 np.asarray(sys.C) * scale[None, :], sys.D, inputs=sys.input_labels, outputs=sys.output_labels)


def _pairs(values: np.ndarray) -> list[list[float]]:
    return [[float(v.real), float(v.imag)] for v in np.sort_complex(np.asarray(values, complex))]


def leak_feature(
    model: Any, tp: TrimPoint, amplitude: float = FEATURE_AMPLITUDE, frequency: float = FEATURE_FREQUENCY
) -> float:
    """f_HALeak = RMS(spool position) / RMS(delta p) over one period of a slow sine command at `tp`.

    Each signal is its trim value plus the linear response: RMS = sqrt(mean^2 + (|G(jw)| a)^2 / 2), with G
    from python-control's `frequency_response` of the closed loop command -> (spool position, delta p).
    """
    omega = 2 * math.pi * frequency
    out = []
    for role in ("spool_position", "delta_p"):
        g = ct.frequency_response(transfer.closed_loop(model, tp, role), [omega])
        mean = float(tp.x[roles.state(model, "spool_position")]) if role == "spool_position" else float(
            tp.x[roles.state(model, "p1")] - tp.x[roles.state(model, "p2")]
        )
        out.append(math.sqrt(mean**2 + 0.5 * (abs(complex(np.ravel(g.complex)[0])) * amplitude) ** 2))
    return out[0] / out[1]


def resolved_operating_point(model: Any, tp: TrimPoint) -> dict[str, float | None]:
    """The operating point as solved (SI): what was asked plus what it resolved to (load in N, seal gap, the
    gap's leak flow at 270 bar, the command that holds the rod there)."""
    op = tp.op
    return {
        "supply_pressure": op.supply_pressure,
        "return_pressure": tp.input(model.input_names[roles.input_(model, "return_pressure")]),
        "load_fraction": tp.load_force / tp.stall_force,
        "load_force": tp.load_force,
        "stall_force": tp.stall_force,
        "rod_position": op.rod_position,
        "position_command": tp.input(model.input_names[roles.input_(model, "position_command")]),
        "leakage": leak_flow_at_reference(model, tp.p),
        "seal_gap": tp.param(roles.param_name(model, "seal_gap")),
        "oil_temperature": op.oil_temperature,
        **{k: float(v) for k, v in op.faults.items()},
    }


def analyze_point(model: Any, params: Any, op: OperatingPoint, *, guess: TrimPoint | None = None) -> PointAnalysis:
    """Trim at `op` and compute every headline number (see `PointSummary`)."""
    tp = trim(model, params, op, guess=guess)
    vc = valve_coefficients(model, tp)
    mode = hydraulic_mode(model, tp)
    systems = {name: build(model, tp) for name, build in SYSTEMS.items()}
    T = systems["closed_loop"]
    bandwidth = bandwidth_rad_s(T)
    stiffness = transfer.dynamic_stiffness(model, tp, STIFFNESS_OMEGA)
    k_min = int(np.argmin(stiffness))
    summary = PointSummary(
        operating_point=resolved_operating_point(model, tp), Kq=vc.Kq, Kc=vc.Kc, Kp=vc.Kp,
        Kp_system=float(np.real(ct.dcgain(systems["spool_to_delta_p_blocked"]))),  # see system_pressure_gain
        omega_h=mode.omega_h, zeta_h=mode.zeta_h, omega_mode=mode.omega_mode, omega_h_rigid=mode.omega_h_rigid,
        hydraulic_stiffness=float(mode.stiffness),
        moving_mass=mode.mass, **margins(systems["loop"]),
        bandwidth_hz=_finite_or_none(bandwidth, lambda v: v / (2 * math.pi)),
        leak_feature=leak_feature(model, tp),
        spool_gain=float(np.real(ct.dcgain(systems["current_to_spool"]))),
        spool_bandwidth_hz=bandwidth_rad_s(systems["current_to_spool"]) / (2 * math.pi),
        min_dynamic_stiffness=float(stiffness[k_min]),
        min_dynamic_stiffness_hz=float(STIFFNESS_OMEGA[k_min] / (2 * math.pi)),
        spool_position=vc.spool_position, delta_p=vc.load_pressure,
        load_force=tp.load_force, stall_force=tp.stall_force, seal_gap=tp.seal_gap,
        closed_loop_poles=_pairs(T.poles()), closed_loop_zeros=_pairs(balanced(T).zeros()),
        trim_residual=tp.residual, frozen_states=list(tp.frozen), notes=list(tp.notes),
    )
    return PointAnalysis(summary, tp, systems)


def sweep(model: Any, params: Any, base: OperatingPoint, spec: SweepSpec) -> list[PointAnalysis]:
    """`analyze_point` at every value of `spec`, each trim started from the previous one."""
    results: list[PointAnalysis] = []
    for op in spec.points(base):
        guess = results[-1].trim if results else None
        try:
            results.append(analyze_point(model, params, op, guess=guess))
        except ComputationError:
            if guess is None:
                raise
            results.append(analyze_point(model, params, op))  # a cold start may still find it
    return results


def pressure_gain_sensitivity(values: np.ndarray, kp_system: np.ndarray) -> np.ndarray:
    """d Kp_system / d(swept value) along a sweep (second-order finite differences, `numpy.gradient`)."""
    return np.gradient(np.asarray(kp_system, float), np.asarray(values, float))


def system_pressure_gain(model: Any, params: Any, op: OperatingPoint) -> float:
    """Kp_system (Pa/m): DC gain spool -> delta p with the rod blocked, trimmed at `op`."""
    return float(np.real(ct.dcgain(transfer.spool_to_delta_p_blocked(model, trim(model, params, op)))))


def pressure_gain_leak_sensitivity(
    model: Any, params: Any, op: OperatingPoint, step: float = 0.05 * LPM
) -> float:
    """d Kp_system / d Q_leak(270 bar) at `op` ((Pa/m) per m^3/s): central difference of two trims, one-sided
    at zero leakage."""
    q = op.leak_flow or 0.0
    lo, hi = (q - step, q + step) if q >= step else (q, q + step)
    kp = [system_pressure_gain(model, params, op.replace(leak_flow=v, seal_gap=None)) for v in (lo, hi)]
    return (kp[1] - kp[0]) / (hi - lo)


def nonlinear_step(
    model: Any, tp: TrimPoint, step: float, times: np.ndarray, output: str = "rod_position"
) -> np.ndarray:
    """Deviation of `output` from trim after a position-command step of `step` (m), by integrating the
    nonlinear DAE with CasADi's IDAS from the trim point (the reference for the linear step response)."""
    k_cmd = roles.input_(model, "position_command")
    k_out = list(model.output_names).index(output)
    u = tp.u.copy()
    u[k_cmd] += step
    pu = ca.vertcat(model.p, model.u)
    dae = {"x": model.x, "z": model.z, "p": pu, "ode": model.ode, "alg": model.alg}
    opts = {"abstol": 1e-12, "reltol": 1e-9, "max_num_steps": 200000}
    sim = ca.integrator("step", "idas", dae, 0.0, np.asarray(times, float), opts)
    x0 = tp.x / state_scales(model)  # the model's own (scaled) states
    res = sim(x0=x0, z0=tp.z, p=np.r_[tp.p, u])
    out = ca.Function("h", [model.x, model.z, model.u, model.p], [model.y[k_out]])
    xs, zs = np.array(res["xf"].full()), np.array(res["zf"].full())
    y = np.array([float(out(xs[:, i], zs[:, i], u, tp.p)) for i in range(xs.shape[1])])
    return y - float(out(x0, tp.z, tp.u, tp.p))


def summary_record(point: PointAnalysis) -> dict[str, Any]:
    """The JSON record of one point in a `linearize` result folder: every `PointSummary` field, plus the
    `margins` block and `poles` list in the layout the report engine reads (reports/SCHEMAS.md: rad/s,
    infinite margins as "inf")."""
    from bench_data.results import to_jsonable

    s = point.summary

    def rad_s(hz: float | None) -> float | None:
        return None if hz is None else 2 * math.pi * hz

    def inf_text(value: float | None) -> float | str | None:
        return "inf" if value is not None and math.isinf(value) else value

    record = to_jsonable(s)
    record["gain_margin_db"], record["phase_margin_deg"] = inf_text(s.gain_margin_db), inf_text(s.phase_margin_deg)
    record["margins"] = {
        "gain_db": inf_text(s.gain_margin_db), "phase_deg": inf_text(s.phase_margin_deg),
        "gain_crossover_rad_s": rad_s(s.gain_crossover_hz), "phase_crossover_rad_s": rad_s(s.phase_crossover_hz),
        "bandwidth_rad_s": rad_s(s.bandwidth_hz),
    }
    record["poles"] = [{"re": re_, "im": im} for re_, im in s.closed_loop_poles]
    record["feature"] = s.leak_feature
    return record
