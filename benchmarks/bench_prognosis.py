"""Benchmark: the prognosis filter step and RUL prediction, against NASA ProgPy on the same degradation model.

1. **One filter update with RLS at 10,000 particles** (target <= 1 ms): `SIRFilter.update` (systematic
   resampling, the RLS-tuned 'time' state model's transition, the KDE measurement log-likelihood) followed by
   `RLSDegradationModel.observe` (σ re-estimated, one RLS step), timed per step over a synthetic leakage history.
2. **One RUL prediction with 1,000 trajectories** (target <= 10 ms): `predict_rul` from the filter's posterior to
   the 6 L/min end of life, with the RLS parameter spread and the compensated noise.
3. **ProgPy on the same degradation model** (a vectorised `PrognosticsModel`: x' = θ₀ + θ₁ τ / 100 FH, τ the
   time; y = b + a x), with the same step: `ParticleFilter` (vectorised, 10,000 particles, its measurement noise
   set to the feature noise; ProgPy has no RLS, so its step does less work) and the `MonteCarlo` predictor with
   1,000 samples to the same event. The ratios ProgPy / ours are reported (target >= 10x).

`run()` returns a Markdown section; `python -m benchmarks.bench_prognosis` prints it. Needs the `progpy` extra
for item 3 (skipped, and said so, without it).
"""

from __future__ import annotations

import os
import time

import numpy as np

N_PARTICLES = 10_000
N_TRAJ = 1_000
DT_FH = 8.0  # one flight (the seed: 6-10 h flights)
STEPS = 60  # flights of history, ~480 FH
TIMED = 200  # timed filter updates (the history replayed)
X_EOL = 6.0  # L/min at 270 bar (end of life)
A_FEAT, B_FEAT = 0.08, 1.0  # f_HALeak = 1 + 0.08 x (relative; the synthetic fleet of the tests)
NOISE = 0.01  # feature noise, relative
THETA = (0.006, 0.0025)  # L/min per FH at t0, its change per 100 FH
HORIZON_FH = 1000.0
TARGET_UPDATE_MS = 1.0
TARGET_PREDICT_MS = 10.0
TARGET_RATIO = 10.0


def _clock() -> np.ndarray:
    """(wall, CPU) seconds: the CPU time of this process is less inflated by the other jobs on the machine."""
    return np.array([time.perf_counter(), time.process_time()])


def _truth() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(0)
    t = DT_FH * np.arange(STEPS + 1)
    x = 0.3 + THETA[0] * t + THETA[1] * t**2 / 200.0  # x' = θ0 + θ1 t / 100
    y = B_FEAT + A_FEAT * x + NOISE * rng.standard_normal(t.size)
    return t, x, y


def _ours() -> dict[str, float]:
    from phm.prognosis import SIRFilter
    from phm.prognosis.measurement import KDEMeasurementModel
    from phm.prognosis.rul import predict_rul
    from phm.prognosis.state import RLSDegradationModel

    rng = np.random.default_rng(1)
    xs, ts = rng.uniform(0, 8, 500), rng.uniform(0, 80, 500)
    # the default configuration's measurement model: with the oil-temperature term (here a zero one), each
    # measurement the pair (feature, temperature)
    meas = KDEMeasurementModel().fit(xs, B_FEAT + A_FEAT * xs + NOISE * rng.standard_normal(xs.size), ts)
    t, x, y = _truth()
    temps = np.random.default_rng(2).uniform(0, 80, t.size)
    times = []
    predicts = []
    pf = model = None
    for rep in range(int(np.ceil(TIMED / STEPS)) + 1):  # the first replay warms up and is not timed
        model = RLSDegradationModel(forgetting=0.99, growth="time").start(0.3, 0.01, t[0], DT_FH)
        pf = SIRFilter(model.transition, meas.log_likelihood, N_PARTICLES, rng=rng).initialize(
            0.3 + 0.1 * rng.standard_normal((N_PARTICLES, 1)))
        for k in range(1, t.size):
            t0 = _clock()
            model.set_step(t[k] - t[k - 1])
            pf.update((y[k], temps[k]))
            model.observe(pf.particles_, pf.weights_, t[k])
            if rep:
                times.append(_clock() - t0)
            if rep and k == t.size // 2:
                t1 = _clock()
                pred = predict_rul(model, pf.particles_, pf.weights_, X_EOL, rng, n_trajectories=N_TRAJ,
                                   dt=DT_FH, horizon=HORIZON_FH)
                predicts.append((_clock() - t1, pred.times.size, float(np.median(pred.samples))))
    upd = np.array(times[:TIMED])
    pr = np.array([p[0] for p in predicts])
    return {
        "update_ms": 1e3 * float(np.median(upd[:, 0])), "update_p90_ms": 1e3 * float(np.quantile(upd[:, 0], 0.9)),
        "update_cpu_ms": 1e3 * float(np.median(upd[:, 1])),
        "predict_ms": 1e3 * float(np.median(pr[:, 0])), "predict_cpu_ms": 1e3 * float(np.median(pr[:, 1])),
        "predict_steps": predicts[0][1],
        "predict_median_rul": predicts[0][2], "n_updates": upd.size, "n_predicts": pr.size,
        "x_est": float(pf.mean()[0]), "x_true": float(x[-1]),
    }


def _progpy() -> dict[str, float] | str:
    try:
        from progpy import PrognosticsModel
        from progpy.predictors import MonteCarlo
        from progpy.state_estimators import ParticleFilter
    except ImportError:
        return "ProgPy not installed (`pip install .[progpy]`): baseline not run"

    class LeakModel(PrognosticsModel):
        inputs = []
        states = ["x", "tau"]
        outputs = ["y"]
        events = ["EOL"]
        is_vectorized = True
        default_parameters = {
            "theta0": THETA[0], "theta1": THETA[1], "a": A_FEAT, "b": B_FEAT, "x_eol": X_EOL,
            "x0": {"x": 0.3, "tau": 0.0}, "process_noise": {"x": 1e-3, "tau": 0.0},
            "measurement_noise": {"y": 0.0},
        }

        def initialize(self, u=None, z=None):
            return self.StateContainer(self.parameters["x0"])

        def next_state(self, x, u, dt):
            p = self.parameters
            rate = p["theta0"] + p["theta1"] * x["tau"] / 100.0
            return self.StateContainer(np.array([np.atleast_1d(x["x"] + rate * dt),
                                                 np.atleast_1d(x["tau"] + dt)]))

        def output(self, x):
            p = self.parameters
            return self.OutputContainer(np.array([np.atleast_1d(p["b"] + p["a"] * x["x"])]))

        def threshold_met(self, x):
            return {"EOL": x["x"] >= self.parameters["x_eol"]}

        def event_state(self, x):
            return {"EOL": np.maximum(1.0 - x["x"] / self.parameters["x_eol"], 0.0)}

    m = LeakModel()
    t, x, y = _truth()
    u = m.InputContainer({})
    times = []
    pf = None
    for rep in range(int(np.ceil(TIMED / STEPS)) + 1):
        pf = ParticleFilter(m, m.initialize(), num_particles=N_PARTICLES, measurement_noise={"y": NOISE}, t0=0.0)
        for k in range(1, t.size):
            t0 = _clock()
            pf.estimate(float(t[k]), u, m.OutputContainer({"y": float(y[k])}), dt=DT_FH)
            if rep:
                times.append(_clock() - t0)
    upd = np.array(times[:TIMED])
    x_final = float(pf.x.mean["x"])
    # MonteCarlo from the posterior at mid-life, 1,000 samples, the same step and horizon
    pf = ParticleFilter(m, m.initialize(), num_particles=N_PARTICLES, measurement_noise={"y": NOISE}, t0=0.0)
    for k in range(1, t.size // 2 + 1):
        pf.estimate(float(t[k]), u, m.OutputContainer({"y": float(y[k])}), dt=DT_FH)
    mc = MonteCarlo(m)
    preds = []
    for _ in range(3):
        t1 = _clock()
        res = mc.predict(pf.x, lambda t, x=None: u, n_samples=N_TRAJ, dt=DT_FH, horizon=HORIZON_FH,
                         save_freq=HORIZON_FH, events=["EOL"], t0=float(t[t.size // 2]))
        preds.append(_clock() - t1)
    preds = np.array(preds)
    toe = np.array([s["EOL"] for s in res.time_of_event if s["EOL"] is not None], dtype=float)
    return {
        "update_ms": 1e3 * float(np.median(upd[:, 0])), "update_p90_ms": 1e3 * float(np.quantile(upd[:, 0], 0.9)),
        "update_cpu_ms": 1e3 * float(np.median(upd[:, 1])),
        "predict_ms": 1e3 * float(np.median(preds[:, 0])), "predict_cpu_ms": 1e3 * float(np.median(preds[:, 1])),
        "x_est": x_final,
        "predict_median_rul": float(np.median(toe) - t[t.size // 2]) if toe.size else float("nan"),
    }


def _reference_ms() -> tuple[float, float]:
    """Median and least wall time of 10,000 standard normal draws: the machine's speed at the moment."""
    rng = np.random.default_rng(0)
    times = []
    for _ in range(300):
        t0 = time.perf_counter()
        rng.standard_normal(N_PARTICLES)
        times.append(time.perf_counter() - t0)
    return 1e3 * float(np.median(times)), 1e3 * float(np.min(times))


def _verdict(ok: bool) -> str:
    return "met" if ok else "not met"


def run() -> str:
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    ref0 = _reference_ms()
    ours = _ours()
    ref1 = _reference_ms()
    base = _progpy()
    lines = [
        "## Prognosis: SIR filter with RLS, RUL prediction (`bench_prognosis`)",
        "",
        f"Synthetic leakage history: {STEPS} flights of {DT_FH:g} FH, x' = {THETA[0]:g} + {THETA[1]:g} t/100 FH "
        f"L/min/FH, feature 1 + {A_FEAT:g} x with {NOISE:g} noise; ours with the default measurement model's "
        "oil-temperature term (each measurement the pair feature, temperature; ProgPy's without); median of "
        f"{ours['n_updates']} timed updates "
        f"and {ours['n_predicts']} predictions (from flight {STEPS // 2}, {ours['predict_steps']} steps of "
        f"{DT_FH:g} FH to the last path's end, {HORIZON_FH:g} FH horizon). One process; load average {load:.2f} "
        f"on {os.cpu_count()} cores at the start: other work on the machine inflates the wall times, less the CPU "
        "times of this process. Targets are judged on the wall time. For scale, 10,000 standard normal draws "
        f"(`Generator.standard_normal`) took a median {ref0[0]:.3f} ms (least {ref0[1]:.3f}) before our runs and "
        f"{ref1[0]:.3f} ms (least {ref1[1]:.3f}) after them: one filter update costs "
        f"{ours['update_ms'] / (0.5 * (ref0[0] + ref1[0])):.0f} such draws.",
        "",
    ]
    if isinstance(base, str):
        lines += [
            "| operation | ours wall (ms) | p90 (ms) | ours CPU (ms) | target |", "|---|---:|---:|---:|---|",
            f"| filter update + RLS, {N_PARTICLES:,} particles | {ours['update_ms']:.3f} | "
            f"{ours['update_p90_ms']:.3f} | {ours['update_cpu_ms']:.3f} | <= {TARGET_UPDATE_MS:g} "
            f"({_verdict(ours['update_ms'] <= TARGET_UPDATE_MS)}) |",
            f"| RUL prediction, {N_TRAJ:,} trajectories | {ours['predict_ms']:.2f} | | "
            f"{ours['predict_cpu_ms']:.2f} | <= {TARGET_PREDICT_MS:g} "
            f"({_verdict(ours['predict_ms'] <= TARGET_PREDICT_MS)}) |",
            "", base,
        ]
        return "\n".join(lines) + "\n"
    r_upd = base["update_ms"] / ours["update_ms"]
    r_pred = base["predict_ms"] / ours["predict_ms"]
    r_upd_cpu = base["update_cpu_ms"] / ours["update_cpu_ms"]
    r_pred_cpu = base["predict_cpu_ms"] / ours["predict_cpu_ms"]
    lines += [
        "| operation | ours wall (ms) | ours CPU (ms) | target | ProgPy wall (ms) | ProgPy CPU (ms) | "
        "ratio wall (CPU) | target ratio |",
        "|---|---:|---:|---|---:|---:|---:|---|",
        f"| filter update + RLS, {N_PARTICLES:,} particles (ProgPy: vectorised `ParticleFilter.estimate`, no RLS) "
        f"| {ours['update_ms']:.3f} (p90 {ours['update_p90_ms']:.3f}) | {ours['update_cpu_ms']:.3f} | "
        f"<= {TARGET_UPDATE_MS:g} ({_verdict(ours['update_ms'] <= TARGET_UPDATE_MS)}) | {base['update_ms']:.2f} | "
        f"{base['update_cpu_ms']:.2f} | {r_upd:.1f}x ({r_upd_cpu:.1f}x) | >= {TARGET_RATIO:g}x "
        f"({_verdict(r_upd >= TARGET_RATIO)}) |",
        f"| RUL prediction, {N_TRAJ:,} trajectories (ProgPy: `MonteCarlo.predict`) | {ours['predict_ms']:.2f} | "
        f"{ours['predict_cpu_ms']:.2f} | <= {TARGET_PREDICT_MS:g} "
        f"({_verdict(ours['predict_ms'] <= TARGET_PREDICT_MS)}) | {base['predict_ms']:.0f} | "
        f"{base['predict_cpu_ms']:.0f} | {r_pred:.0f}x ({r_pred_cpu:.0f}x) | >= {TARGET_RATIO:g}x "
        f"({_verdict(r_pred >= TARGET_RATIO)}) |",
        "",
        f"Same answers, roughly: final leakage estimate {ours['x_est']:.3f} (ours) and {base['x_est']:.3f} "
        f"(ProgPy) against {ours['x_true']:.3f} L/min true; median RUL at mid-history "
        f"{ours['predict_median_rul']:.0f} FH (ours, RLS-tuned law with its parameter uncertainty) and "
        f"{base['predict_median_rul']:.0f} FH (ProgPy, the true law with its process noise).",
        "ProgPy's step holds no RLS and no σ re-estimation (its model's parameters are fixed and known); ours "
        "does both. ProgPy's default resampler is filterpy's `residual_resample`, biased (it normalises "
        "w - floor(Nw) instead of Nw - floor(Nw); `tests/test_phm_filter.py` shows the count test rejecting it).",
    ]
    return "\n".join(lines) + "\n"


if __name__ == "__main__":
    print(run())
