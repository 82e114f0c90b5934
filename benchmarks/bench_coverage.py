"""Benchmark: coverage of the calibration's 95 % posterior intervals on units never used elsewhere (issue 14).

Hidden units are drawn from the production tolerances in *every* toleranced parameter (the estimated ones and
the ones the calibration holds at nominal, so the consider term is exercised), from three distributions of the
same 1-sigma spread: normal (as the prior assumes), uniform (+-sqrt(3) sigma) and skewed (a standardised gamma
with shape 2: skewness sqrt(2)); and a bench the identification does not model: the same normal draws with the
chamber pressures and the rod position measured through an unmodelled first-order lag (`VARIANT_LAG_S`), a model
variant of the measurement chain. Each unit's campaign (three supply/load conditions fitted, one held out, 2 s
at 500 Hz with white sensor noise) is calibrated with the `Calibrator` defaults (prior = tolerances, MAP,
consider covariance, prewhitened noise model), and scored against its truth:

- empirical coverage of the 95 % intervals per parameter and overall (target 90-98 %),
- mean posterior/prior std ratio per parameter and the classes the runs gave,
- error of the seal gap `leak_gap` (h_leak) in um and of the leakage at 270 bar in L/min.

The model is the small stiff servo-valve + cylinder DAE of tests/toy_model.py, which shares the structure of the
EHSA model (coil, second-order spool, two compressible chambers, rod with friction, PI loop, Eq. 5 leak path as
an algebraic variable) and fits in seconds; the full EHSA model's fits take ~200 s each on an idle core (far
more on the loaded machine), so a 24-unit study of it does not fit the time given (stated in the section).

`python -m benchmarks.run coverage` (all units) updates RESULTS.md; `COVERAGE_UNITS=8` runs a smaller study.
"""

from __future__ import annotations

import os
import resource
import time
from dataclasses import dataclass

import numpy as np

#: 270 bar: the pressure drop at which the seed quotes leakage (3.03 L/min at 270 bar)
DELTA_P_LEAK = 270e5  # Pa
#: supply (Pa) and load (N) of the toy campaign's runs; the last is held out
CONDITIONS = ((300e5, 0.0), (345e5, 2e4), (320e5, 4e4), (335e5, 3e4))
#: white sensor noise (SI), as a 16-bit bench roughly (the tests' toy campaign)
NOISE = {"rod_position": 2e-6, "delta_p": 2e4, "p1": 2e4, "p2": 2e4, "spool_position": 2e-7,
         "coil_current_1": 2e-5, "coil_current_2": 2e-5}
OUTPUTS = tuple(NOISE)
#: model variant: the pressure transducers and the rod LVDT with an unmodelled first-order lag of this time
#: constant (s): plausible for a strain-gauge pressure transducer with its amplifier and an LVDT demodulator's
#: output filter (0.5-2 ms, plausible estimate); not in the identification's model. The coil-current shunts and
#: the spool LVDT of a servo-valve bench are far faster and are left unlagged.
VARIANT_LAG_S = 1.0e-3
VARIANT_CHANNELS = ("rod_position", "delta_p", "p1", "p2")
#: the study: (distribution, variant, number of units); seeds from 5000 up, used nowhere else
STUDY = (("normal", False, 8), ("uniform", False, 6), ("skewed", False, 6), ("normal", True, 4))
SEED0 = 5000
Z95 = 1.959963984540054


def standard_draws(distribution: str, n: int, rng: np.random.Generator) -> np.ndarray:
    """`n` draws of zero mean and unit variance: "normal", "uniform" (+-sqrt 3) or "skewed" (gamma shape 2,
    standardised: skewness sqrt 2)."""
    if distribution == "normal":
        return rng.standard_normal(n)
    if distribution == "uniform":
        return rng.uniform(-np.sqrt(3.0), np.sqrt(3.0), n)
    if distribution == "skewed":
        return (rng.gamma(2.0, 1.0, n) - 2.0) / np.sqrt(2.0)
    raise ValueError(f"distribution must be normal, uniform or skewed, got {distribution!r}")


def hidden_unit(distribution: str, seed: int):
    """A toy unit differing from nominal in every toleranced parameter, drawn from `distribution`."""
    from tests.toy_model import ToyParameters

    nominal = ToyParameters.nominal()
    rng = np.random.default_rng(seed)
    values = nominal.nominal_values + nominal.sigma * standard_draws(distribution, len(nominal.names), rng)
    return nominal.with_values(np.clip(values, nominal.lower, nominal.upper))


def campaign(unit, seed: int, variant: bool = False, duration: float = 2.0, rate: float = 500.0) -> list:
    """Bench runs of `unit` (IDAS at rtol 1e-9 plus white sensor noise); with `variant`, the outputs of
    `VARIANT_CHANNELS` through a first-order lag of `VARIANT_LAG_S` first (a measurement chain the
    identification does not model)."""
    from scipy.signal import lfilter

    from identification.data import RunData
    from identification.simulator import IntegratorOptions, Simulator, full_dae
    from tests.toy_model import bench_stimulus, build_toy_model

    model = build_toy_model()
    rng = np.random.default_rng(seed)
    dae = full_dae(model, OUTPUTS)
    a = np.exp(-1.0 / (rate * VARIANT_LAG_S))
    runs = []
    for supply, load in CONDITIONS:
        st = bench_stimulus(duration, rate, supply, load)
        U = np.column_stack([st[n] for n in model.input_names])
        sim = Simulator(dae, len(U), 1.0 / rate, [], method="idas", x_scale=np.array(list(
            model.integrator_state_scale.values())), options=IntegratorOptions(rtol=1e-9, atol=1e-10))
        Y = sim.simulate(model.initial_state(unit, U[0])[0], np.zeros(1), unit.values, U)
        channels = {n: st[n] for n in model.input_names}
        for k, o in enumerate(OUTPUTS):
            y = Y[:, k]
            if variant and o in VARIANT_CHANNELS:  # the lag started at the first sample (the run starts at rest)
                y = lfilter([1.0 - a], [1.0, -a], y - y[0]) + y[0]
            channels[o] = y + NOISE[o] * rng.standard_normal(len(y))
        runs.append(RunData(f"s{supply / 1e5:.0f}_l{load / 1e3:.0f}", st["time"], channels,
                            {"serial_number": f"HIDDEN-{seed}"}))
    return runs


def calibrator(runs: list):
    """The Calibrator with its defaults except what the toy needs (its table and model, 1 s then whole-record
    windows from 0 s, the accurate integrator at the data's rtol 1e-9)."""
    from identification import Calibrator, IntegratorOptions, WindowSpec
    from tests.toy_model import ToyParameters, build_toy_model

    return Calibrator(model=build_toy_model(), table=ToyParameters.nominal(), holdout=[runs[-1].name],
                      window=WindowSpec(rate_hz=100.0, start_s=0.0, lengths_s=(1.0, None), burn_in_s=0.0),
                      integrator=IntegratorOptions(rtol=1e-9, atol=1e-10))


@dataclass(frozen=True)
class UnitScore:
    label: str
    covered: dict[str, bool]
    std_ratio: dict[str, float]
    determination: dict[str, str]
    gap_error_um: float
    leak_error_lpm: float
    leak_ci_covered: bool
    rod_fit: float
    dp_fit: float
    cpu_s: float


def score_unit(label: str, distribution: str, seed: int, variant: bool) -> UnitScore:
    """Calibrate one hidden unit and score it against its truth."""
    from tests.toy_model import leak_flow

    unit = hidden_unit(distribution, seed)
    runs = campaign(unit, seed + 1, variant)
    t0 = time.process_time()
    cal = calibrator(runs).fit(runs)
    cpu = time.process_time() - t0
    truth = dict(zip(unit.names, unit.values.tolist(), strict=True))
    covered = {p.name: bool(p.ci95_low <= truth[p.name] <= p.ci95_high) for p in cal.parameters_}
    gap = next(p for p in cal.parameters_ if p.name == "leak_gap")
    q = leak_flow(gap.estimate, DELTA_P_LEAK)
    q_true = leak_flow(truth["leak_gap"], DELTA_P_LEAK)
    q_lo, q_hi = leak_flow(max(gap.ci95_low, 1e-9), DELTA_P_LEAK), leak_flow(gap.ci95_high, DELTA_P_LEAK)
    fits = {f.channel: f.fit_percent for f in cal.validation_}
    return UnitScore(
        label, covered, {p.name: p.std_ratio for p in cal.parameters_},
        {p.name: p.determination for p in cal.parameters_}, (gap.estimate - truth["leak_gap"]) * 1e6,
        (q - q_true) * 60000.0, bool(q_lo <= q_true <= q_hi), fits.get("rod_position", float("nan")),
        fits.get("delta_p", float("nan")), cpu,
    )


def units(limit: int | None = None) -> list[tuple[str, str, int, bool]]:
    """(label, distribution, seed, variant) of the study's hidden units, at most `limit` of them spread over the
    groups."""
    out = []
    seed = SEED0
    for distribution, variant, n in STUDY:
        for _ in range(n):
            out.append((f"{distribution}{' + transducer lag' if variant else ''}", distribution, seed, variant))
            seed += 10
    if limit is not None and limit < len(out):
        pick = np.linspace(0, len(out) - 1, limit).round().astype(int)
        out = [out[i] for i in sorted(set(pick))]
    return out


def summarise(scores: list[UnitScore]) -> dict:
    """Coverage per parameter and overall, mean std ratio and class counts per parameter, leakage errors."""
    names = list(scores[0].covered)
    per = {n: float(np.mean([s.covered[n] for s in scores])) for n in names}
    return {
        "coverage": per,
        "overall": float(np.mean([s.covered[n] for s in scores for n in names])),
        "std_ratio": {n: float(np.mean([s.std_ratio[n] for s in scores])) for n in names},
        "classes": {n: {c: sum(s.determination[n] == c for s in scores)
                        for c in ("determined", "partly determined", "not determined")} for n in names},
        "gap_error_um": np.array([s.gap_error_um for s in scores]),
        "leak_error_lpm": np.array([s.leak_error_lpm for s in scores]),
        "leak_ci_coverage": float(np.mean([s.leak_ci_covered for s in scores])),
    }


def run() -> str:
    limit = int(os.environ["COVERAGE_UNITS"]) if os.environ.get("COVERAGE_UNITS") else None
    chosen = units(limit)
    t0, c0 = time.perf_counter(), resource.getrusage(resource.RUSAGE_SELF).ru_utime
    scores = [score_unit(*u) for u in chosen]
    wall = time.perf_counter() - t0
    cpu = resource.getrusage(resource.RUSAGE_SELF).ru_utime - c0
    s = summarise(scores)
    groups = sorted({sc.label for sc in scores})
    lines = [
        "## Coverage of the calibration's 95 % posterior intervals (issue 14)",
        "",
        f"{len(scores)} hidden units of the toy EHSA model (tests/toy_model.py; every toleranced parameter drawn, "
        f"seeds {SEED0}+, used nowhere else): " + ", ".join(
            f"{sum(sc.label == g for sc in scores)} {g}" for g in groups) + ". Each calibrated with the "
        "Calibrator defaults (prior = production tolerances, posterior mode, consider covariance of the 3 "
        "unestimated toleranced parameters and the sensor gains, prewhitened noise model) on 3 runs of 2 s, "
        "one run held out. "
        f"{wall:.0f} s wall, {cpu:.0f} s CPU (fits alone: {sum(sc.cpu_s for sc in scores):.0f} s CPU), "
        f"load average {os.getloadavg()[0]:.1f} at the end.",
        "",
        f"**Overall coverage {100 * s['overall']:.1f} %** of {len(scores) * len(s['coverage'])} intervals "
        "(target 90-98 %).",
        "",
        "| parameter | coverage | mean posterior/prior std | determined / partly / not |",
        "|---|---:|---:|---|",
    ]
    for n, c in s["coverage"].items():
        k = s["classes"][n]
        lines.append(f"| {n} | {100 * c:.0f} % | {s['std_ratio'][n]:.2f} | {k['determined']} / "
                     f"{k['partly determined']} / {k['not determined']} |")
    lines += ["", "| group | units | coverage | worst held-out rod / delta_p fit (%) |", "|---|---:|---:|---|"]
    for g in groups:
        sub = [sc for sc in scores if sc.label == g]
        cov = np.mean([v for sc in sub for v in sc.covered.values()])
        lines.append(f"| {g} | {len(sub)} | {100 * cov:.1f} % | {min(sc.rod_fit for sc in sub):.1f} / "
                     f"{min(sc.dp_fit for sc in sub):.1f} |")
    ge, le = s["gap_error_um"], s["leak_error_lpm"]
    lines += [
        "",
        f"Seal gap (leak_gap, nominal 15 um, tolerance 1.5 um): error RMS {np.sqrt(np.mean(ge**2)):.3f} um, "
        f"largest {np.max(np.abs(ge)):.3f} um. Leakage at 270 bar from the estimated gap: error RMS "
        f"{np.sqrt(np.mean(le**2)):.3f} L/min, largest {np.max(np.abs(le)):.3f} L/min; its interval (mapped from "
        f"the gap's) covered the truth in {100 * s['leak_ci_coverage']:.0f} % of the units.",
        "",
        "Not in this study: the full EHSA model on virtual-bench campaigns (its default fit takes ~200 s per unit "
        "on an idle core; the machine was shared by seven engineers), and the injected-leakage runs (the toy has "
        "no by-pass restrictor).",
        "",
    ]
    return "\n".join(lines)


if __name__ == "__main__":
    print(run())
