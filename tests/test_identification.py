"""Identification machinery on a small stiff servo-valve + cylinder DAE with known parameters (tests/toy_model.py).

The estimator, its covariance and the identifiability analysis are the real ones; only the model is small, so
that a whole staged calibration takes seconds. The reduction: 3 supply/load conditions + 1 held out, 2 s records
at 500 Hz, outputs compared at 100 Hz (the reference campaign has 12 runs of 18 s at 500 Hz).
"""

from __future__ import annotations

import numpy as np
import pytest

from bench_data.errors import BadInputError
from identification.calibrator import Calibrator, WindowSpec
from identification.data import RunData
from identification.problem import Experiment, MultiExperimentProblem, parameter_space
from identification.simulator import IntegratorOptions, Simulator, full_dae, reduce_dae
from identification.solver import levenberg_marquardt
from identification.stages import default_stages, solve_pass, state_channels
from identification.uncertainty import analyse, classify, prewhitened_meat
from identification.validation import nrmse_fit
from tests.toy_model import ToyParameters, bench_stimulus, build_toy_model

MODEL = build_toy_model()
NOMINAL = ToyParameters.nominal()
OUTPUTS = ("rod_position", "delta_p", "spool_position", "coil_current_1", "coil_current_2", "p1", "p2")
NOISE = {"rod_position": 2e-6, "delta_p": 2e4, "p1": 2e4, "p2": 2e4, "spool_position": 2e-7,
         "coil_current_1": 2e-5, "coil_current_2": 2e-5}  # SI, white, as a 16-bit bench roughly
CONDITIONS = ((300e5, 0.0), (345e5, 2e4), (320e5, 4e4), (335e5, 3e4))  # supply Pa, load N; the last held out


def toy_unit(seed: int, everything: bool = False) -> ToyParameters:
    """A unit drawn from the tolerances: in the estimated parameters only (the others nominal, the model
    structure exact), or in every toleranced parameter (as a real unit: the unestimated ones differ too)."""
    drawn = NOMINAL.draw(np.random.default_rng(seed))
    if everything:
        return drawn
    return NOMINAL.replace(**{n: drawn.values[drawn.names.index(n)] for n in MODEL.default_estimated})


def toy_campaign(unit: ToyParameters, seed: int, duration: float = 2.0, rate: float = 500.0,
                 serial: str = "TOY-1") -> list[RunData]:
    """Bench runs of `unit`: accurate (IDAS) closed-loop simulation plus white sensor noise."""
    rng = np.random.default_rng(seed)
    dae = full_dae(MODEL, OUTPUTS)
    runs = []
    for supply, load in CONDITIONS:
        st = bench_stimulus(duration, rate, supply, load)
        U = np.column_stack([st[n] for n in MODEL.input_names])
        sim = Simulator(dae, len(U), 1.0 / rate, [], method="idas", x_scale=np.array(list(
            MODEL.integrator_state_scale.values())), options=IntegratorOptions(rtol=1e-9, atol=1e-10))
        Y = sim.simulate(MODEL.initial_state(unit, U[0])[0], np.zeros(1), unit.values, U)
        channels = {n: st[n] for n in MODEL.input_names}
        for k, o in enumerate(OUTPUTS):
            channels[o] = Y[:, k] + NOISE[o] * rng.standard_normal(len(Y))
        runs.append(RunData(f"s{supply / 1e5:.0f}_l{load / 1e3:.0f}", st["time"], channels,
                            {"serial_number": serial}))
    return runs


def calibrate(runs: list[RunData], **kw) -> Calibrator:
    # the toy's data are simulated at rtol 1e-9 and its noise is small: the accurate pass needs rtol 1e-9 too
    return Calibrator(model=MODEL, table=NOMINAL, holdout=[runs[-1].name],
                      window=WindowSpec(rate_hz=100.0, start_s=0.0, lengths_s=(1.0, None), burn_in_s=0.0),
                      integrator=IntegratorOptions(rtol=1e-9, atol=1e-10), **kw).fit(runs)


@pytest.fixture(scope="module")
def unit_a():
    """Exact model structure (unestimated parameters nominal): no consider covariance needed."""
    unit = toy_unit(11)
    return unit, calibrate(toy_campaign(unit, seed=2), consider=False)


# --- simulator ----------------------------------------------------------------------------------------------

@pytest.mark.parametrize(("method", "tol"), [("idas", 5e-2), ("fixed", 1e-5)])
def test_parameter_jacobian_matches_central_differences(method, tol):
    """Exact derivatives: IDAS forward sensitivities against differences of the (variable-step, hence slightly
    noisy) integrator, worst sample over the record (the step edges, where the smoothed Coulomb friction
    switches, dominate); the fixed-step chain's AD against its own differences to rounding."""
    dae = full_dae(MODEL, ("rod_position", "delta_p", "spool_position"))
    st = bench_stimulus(0.4, 500.0, 330e5, 2e4)
    U = np.column_stack([st[n] for n in MODEL.input_names])
    sens = [NOMINAL.names.index(n) for n in ("valve_gain", "bulk_modulus", "leak_gap")]
    sigma = NOMINAL.sigma[sens]
    opts = IntegratorOptions(rtol=1e-9, atol=1e-10)
    sim = Simulator(dae, len(U), 1 / 500.0, sens, method=method, sens_scale=sigma, options=opts,
                    x_scale=np.array(list(MODEL.integrator_state_scale.values())))
    x0, _ = MODEL.initial_state(NOMINAL, U[0])
    _, J = sim.jacobian(x0, np.zeros(1), NOMINAL.values, U)
    for j, i in enumerate(sens):
        h = 1e-2
        up, dn = NOMINAL.values.copy(), NOMINAL.values.copy()
        up[i] += h * sigma[j]
        dn[i] -= h * sigma[j]
        fd = (sim.simulate(x0, np.zeros(1), up, U) - sim.simulate(x0, np.zeros(1), dn, U)).T.ravel() / (2 * h)
        assert np.max(np.abs(J[:, j] - fd)) <= tol * np.max(np.abs(fd))


def test_residual_jacobian_is_the_derivative_of_the_residuals_with_the_start_held():
    """The problem's Jacobian (fixed-step sensitivities, filter, block means, offsets) against central
    differences of its own residuals, each run started from the model's steady state for the pass's parameters
    (`start_at`), at a point away from them, with a load so that the start depends on the parameters."""
    runs = toy_campaign(toy_unit(11), seed=2, duration=0.6)[:2]
    dae = full_dae(MODEL, ("rod_position", "delta_p"))
    space = parameter_space(NOMINAL, ("valve_gain", "bulk_modulus", "leak_gap"))
    exps = []
    for run in runs:
        U = run.matrix(dae.input_names)
        exps.append(Experiment(run, U, run.matrix(dae.output_names), lambda p, U=U: MODEL.initial_state(
            NOMINAL.replace(**dict(zip(NOMINAL.names, p, strict=True))), U[0])[0], 1))
    prob = MultiExperimentProblem(dae, exps, space, NOMINAL.values, method="fixed", nuisance="shared",
                                  scales=np.array([2e-6, 2e4]), start_at=NOMINAL.values)
    w = prob.initial_guess(np.array([0.8, -0.5, 1.2]))
    _, J = prob.residuals(w, True)
    for j in range(prob.size):
        e = np.zeros(prob.size)
        e[j] = 1e-3
        fd = (prob.residuals(w + e)[0] - prob.residuals(w - e)[0]) / 2e-3
        # the Newton iterations of each step are capped (fixed cost), so the implicit-function derivative holds
        # to about 1e-4 here; a start moving with the parameters was 13-16 % off on the EHSA
        assert np.linalg.norm(J[:, j] - fd) <= 1e-3 * np.linalg.norm(fd)


def test_fixed_step_approaches_the_accurate_integrator_at_second_order():
    dae = full_dae(MODEL, ("rod_position", "delta_p"))
    st = bench_stimulus(0.5, 500.0, 330e5, 2e4)
    U = np.column_stack([st[n] for n in MODEL.input_names])
    x0, _ = MODEL.initial_state(NOMINAL, U[0])
    scale = np.array(list(MODEL.integrator_state_scale.values()))
    ref = Simulator(dae, len(U), 1 / 500.0, [], method="idas", x_scale=scale,
                    options=IntegratorOptions(rtol=1e-11, atol=1e-12)).simulate(x0, np.zeros(1), NOMINAL.values, U)
    err = [np.max(np.abs(Simulator(dae, len(U), 1 / 500.0, [], method="fixed", substeps=s, x_scale=scale)
                         .simulate(x0, np.zeros(1), NOMINAL.values, U) - ref)[:, 1]) for s in (2, 4)]
    assert 3.0 < err[0] / err[1] < 5.5  # trapezoid: halving the step quarters the error


def test_stage_models_keep_only_what_their_outputs_need():
    reads = state_channels(MODEL)
    assert reads["spool_position"] == ("spool_position", 1.0)
    servo, actuator, closed = default_stages(MODEL)
    sv = reduce_dae(MODEL, servo.forced, servo.outputs)
    assert sv.state_names == ("spool_position", "spool_velocity")
    assert sv.input_names == ("coil_current_1",)  # the toy's spool feels no flow force from p1, p2
    act = reduce_dae(MODEL, actuator.forced, actuator.outputs)
    assert act.state_names == ("rod_position", "rod_velocity", "p1", "p2")
    assert "spool_position" in act.input_names and act.alg_names == ("leak_flow",)
    used = {MODEL.param_names[i] for i in act.used_parameters()}
    assert "leak_gap" in used and "valve_gain" not in used
    assert len(reduce_dae(MODEL, closed.forced, closed.outputs).state_names) == len(MODEL.state_names)


# --- solver and uncertainty on problems with known answers -------------------------------------------------

def test_levenberg_marquardt_reaches_the_linear_least_squares_solution_and_respects_bounds():
    rng = np.random.default_rng(3)
    A = rng.standard_normal((200, 4))
    b = A @ np.array([1.0, -2.0, 0.5, 3.0]) + 0.01 * rng.standard_normal(200)

    def fun(x, jac):
        return A @ x - b, (A if jac else None)

    inf = np.full(4, np.inf)
    res = levenberg_marquardt(fun, np.zeros(4), -inf, inf)
    assert np.allclose(res.x, np.linalg.lstsq(A, b, rcond=None)[0], atol=1e-8)
    capped = levenberg_marquardt(fun, np.zeros(4), -inf, np.array([np.inf, np.inf, np.inf, 2.0]))
    assert capped.x[3] == pytest.approx(2.0)



def test_levenberg_marquardt_with_the_jacobian_at_trial_takes_the_same_steps_with_fewer_calls():
    """Rosenbrock's residuals (10 (x2 - x1^2), 1 - x1) from (-1.2, 1): the optimum (1, 1) either way and the same
    iterates; with `jacobian_at_trial` a trial after an accepted step is one call with the Jacobian (none more
    if accepted), after a rejected one a residual call (and a Jacobian call if accepted)."""
    calls = {True: 0, False: 0}

    def fun(x, jac):
        calls[jac] += 1
        r = np.array([10.0 * (x[1] - x[0] ** 2), 1.0 - x[0]])
        return r, (np.array([[-20.0 * x[0], 10.0], [-1.0, 0.0]]) if jac else None)

    inf = np.full(2, np.inf)
    plain = levenberg_marquardt(fun, np.array([-1.2, 1.0]), -inf, inf, max_iter=100, ftol_abs=0.0)
    n_plain = dict(calls)
    calls.update({True: 0, False: 0})
    trial = levenberg_marquardt(fun, np.array([-1.2, 1.0]), -inf, inf, max_iter=100, ftol_abs=0.0,
                                jacobian_at_trial=True)
    assert np.allclose(trial.x, [1.0, 1.0], atol=1e-6) and np.array_equal(trial.x, plain.x)
    assert [h["cost"] for h in trial.history] == [h["cost"] for h in plain.history]
    after = [True] + [h["accepted"] for h in trial.history[:-1]]  # was the previous step accepted?
    rejected_then_accepted = sum(h["accepted"] and not a for h, a in zip(trial.history, after, strict=True))
    assert sum(not h["accepted"] for h in trial.history) > 0  # the case has rejections to test
    assert calls == {True: 1 + sum(after) + rejected_then_accepted, False: len(after) - sum(after)}
    accepted = sum(h["accepted"] for h in plain.history)
    assert n_plain == {True: accepted + 1, False: plain.iterations + 1}


@pytest.mark.parametrize("phi", [0.0, 0.9, 0.97])
def test_prewhitened_intervals_match_the_spread_of_the_estimate_with_coloured_noise(phi):
    """Linear regression with AR(1) noise: the prewhitened sandwich standard deviation (VAR(1) + Andrews
    bandwidth, chosen from the residuals) matches the Monte-Carlo spread of the estimate; with white noise it
    is the textbook one, with phi 0.9 the white-noise formula is ~4x too small. No lag cap: at phi 0.97 the
    correlation length (~33 samples) would have been cut by the old 40-lag cap's Bartlett window."""
    from scipy.signal import lfilter

    from identification.problem import Segment

    rng = np.random.default_rng(5)
    n = 2000
    t = np.linspace(0, 1, n)
    A = np.column_stack([np.sin(2 * np.pi * t), t])
    Hinv = np.linalg.inv(A.T @ A)
    ests, hac_sd, white_sd = [], [], []
    for _ in range(150):
        y = A @ np.array([1.0, 2.0]) + lfilter([1.0], [1.0, -phi], rng.standard_normal(n))
        x = np.linalg.lstsq(A, y, rcond=None)[0]
        r = y - A @ x
        meat, noise = prewhitened_meat(A, r, [Segment(0, 0, 0, n)])
        ests.append(x[0])
        hac_sd.append(np.sqrt((Hinv @ meat @ Hinv)[0, 0]))
        white_sd.append(np.sqrt(Hinv[0, 0] * r @ r / (n - 2)))
    mc = np.std(ests)
    assert 0.8 < np.median(hac_sd) / mc < 1.25
    if phi == 0.0:
        assert np.median(hac_sd) / np.median(white_sd) == pytest.approx(1.0, abs=0.05)
    else:
        assert np.median(white_sd) / mc < 0.4


def test_nrmse_fit_is_matlab_compare():
    y = np.array([1.0, 2.0, 3.0, 4.0])
    yhat = np.array([1.0, 2.5, 3.0, 3.5])
    assert nrmse_fit(y, yhat) == pytest.approx(100 * (1 - np.sqrt(0.5) / np.sqrt(5.0)))
    assert nrmse_fit(y, y) == 100.0


def test_a_parameter_the_runs_cannot_see_is_reported_not_determined():
    """coil_current_2 is read by no state but the first coil's: with a run holding the rod still at no load
    the mass and the Coulomb friction do not act; they must come out not determined, with no interval
    pretending otherwise: infinite without the prior, the prior's own with it."""
    runs = toy_campaign(toy_unit(11), seed=2, duration=1.0)
    st = {n: np.full_like(runs[0].time, v) for n, v in
          (("position_command", 0.0), ("supply_pressure", 330e5), ("return_pressure", 5e5), ("load_force", 0.0))}
    still = RunData("still", runs[0].time, {**runs[0].channels, **st}, runs[0].metadata)
    dae = full_dae(MODEL, ("rod_position", "delta_p"))
    space = parameter_space(NOMINAL, ("mass", "coulomb_friction", "leak_gap"))
    U = still.matrix(dae.input_names)
    exp = Experiment(still, U, still.matrix(dae.output_names), lambda p: MODEL.initial_state(
        NOMINAL.replace(**dict(zip(NOMINAL.names, p, strict=True))), U[0])[0], 1)
    prob = MultiExperimentProblem(dae, [exp], space, NOMINAL.values, method="fixed", nuisance="none",
                                  scales=np.array([2e-6, 2e4]))
    r, J = prob.residuals(prob.initial_guess(), True)
    unc = analyse(J, r, prob.segments, space, prob.initial_guess())
    assert unc.determination[:2] == ("not determined", "not determined")
    w = prob.initial_guess()
    Jp = np.vstack([J, np.eye(len(w))[: len(space.names)]])  # the tolerance prior's rows
    post = analyse(Jp, np.concatenate([r, w[: len(space.names)]]), prob.segments, space, w,
                   n_prior_rows=len(space.names))
    assert post.determination[:2] == ("not determined", "not determined")
    assert post.std_tolerances[:2] == pytest.approx([1.0, 1.0], abs=0.02)  # posterior = prior
    assert post.data_share[:2] == pytest.approx([0.0, 0.0], abs=0.04)


def test_a_parameter_lost_next_to_a_large_offset_column_gets_infinite_not_zero_spread():
    """Hand-built case: a parameter whose column is 1e-12 of an offset column's. The pseudo-inverse of J'J drops
    its direction (its variance would read zero); it must come out with infinite spread, not identifiable,
    while a parameter with a clear effect keeps its finite spread."""
    from identification.problem import Segment

    n = 400
    t = np.linspace(0.0, 1.0, n)
    r = 0.01 * np.random.default_rng(3).standard_normal(n)
    offset = 1e4 * np.ones(n)
    lost = analyse(np.column_stack([1e-12 * np.cos(2 * np.pi * t), offset]), r, [Segment(0, 0, 0, n)],
                   parameter_space(NOMINAL, ("coulomb_friction",)), np.zeros(2))
    assert lost.std[0] == np.inf and lost.determination[0] == "not determined"
    assert "null direction" in lost.reason[0]
    seen = analyse(np.column_stack([np.sin(2 * np.pi * t), offset]), r, [Segment(0, 0, 0, n)],
                   parameter_space(NOMINAL, ("mass",)), np.zeros(2))
    assert np.isfinite(seen.std[0]) and seen.std_tolerances[0] < 0.1 and seen.determination[0] == "determined"


@pytest.mark.parametrize(("info", "verdict"), [(1.0 / 0.3**2 - 1.0, "determined"),
                                               (1.0 / 0.7**2 - 1.0, "partly determined"),
                                               (1.0 / 0.95**2 - 1.0, "not determined")])
def test_the_posterior_of_a_linear_gaussian_problem_is_the_conjugate_one_and_classifies_it(info, verdict):
    """One parameter, y = a x + white noise (std 1), prior a ~ N(0, 1): the posterior variance is
    1 / (1 + x'x) (conjugate Gaussian). With x'x chosen for posterior/prior std ratios 0.3, 0.7 and 0.95 the
    analysis returns that ratio, data share 1 - ratio^2, and each of the three verdicts."""
    from identification.problem import Segment

    rng = np.random.default_rng(8)
    n = 4000
    x = rng.standard_normal(n)
    x *= np.sqrt(info / (x @ x))
    noise = rng.standard_normal(n)
    noise /= np.sqrt(noise @ noise / n)
    y = 0.4 * x + noise
    a = (x @ y) / (x @ x + 1.0)  # the posterior mode
    J = np.concatenate([-x, [1.0]])[:, None]  # residuals (y - a x, a - 0): d/da
    r = np.concatenate([y - a * x, [a]])
    unc = analyse(J, r, [Segment(0, 0, 0, n)], parameter_space(NOMINAL, ("mass",)), np.array([a]),
                  n_prior_rows=1)
    expect = np.sqrt(1.0 / (1.0 + info))
    assert unc.std_tolerances[0] == pytest.approx(expect, rel=0.05)
    assert unc.data_share[0] == pytest.approx(1.0 - unc.std_tolerances[0] ** 2)
    assert unc.determination[0] == verdict


def test_classify_states_the_statistic_and_never_an_accuracy():
    assert classify(0.5, False)[0] == "determined"
    assert classify(0.51, False)[0] == "partly determined"
    assert classify(0.9, False)[0] == "not determined"
    assert classify(0.2, True)[0] == "not determined" and "null direction" in classify(0.2, True)[1]
    assert "0.51 of the production tolerance" in classify(0.51, False)[1]


# --- the calibration ---------------------------------------------------------------------------------------

def _check_unit(unit: ToyParameters, cal: Calibrator, at_least: int, misses: int = 0) -> None:
    """At least `at_least` parameters determined; every estimate (whatever its class) within three posterior
    standard deviations of the truth and the truth within its 95 % interval; with `misses` > 0, that many may
    fall outside their 95 % interval (intervals are per parameter: the chance that all k of them cover is only
    0.95^k)."""
    assert sum(p.determination == "determined" for p in cal.parameters_) >= at_least
    outside = 0
    for p in cal.parameters_:
        true = unit.values[unit.names.index(p.name)]
        assert abs(p.estimate - true) <= 3.0 * p.std, p
        outside += not p.ci95_low <= true <= p.ci95_high
    assert outside <= misses
    fits = {f.channel: f.fit_percent for f in cal.validation_}
    assert fits["rod_position"] >= 95.0 and fits["delta_p"] >= 90.0


def test_calibration_finds_the_unit_within_its_intervals(unit_a):
    unit, cal = unit_a
    _check_unit(unit, cal, at_least=6)
    assert [s.name for s in cal.result_.stages] == ["servo-valve", "actuator", "closed-loop"]
    assert "accurate integrator" in cal.solver_result_.status
    doc = cal.result_.to_dict()
    assert {p["name"] for p in doc["parameters"]} == set(MODEL.default_estimated)


@pytest.fixture(scope="module")
def unit_b():
    """A realistic unit: every toleranced parameter drawn (the consider covariance is needed)."""
    unit = toy_unit(2026, everything=True)
    return unit, calibrate(toy_campaign(unit, seed=7, serial="TOY-2"))


def test_calibration_finds_a_second_unit_drawn_with_another_seed_in_every_parameter(unit_b):
    """A realistic unit: the unestimated parameters (piston areas, dead volume) differ from nominal too. The
    consider covariance widens the intervals of the estimates they confound (the bulk modulus with the dead
    volume), so every interval still holds its true value. (The intervals are calibrated over
    the production population: a unit far in its tail, e.g. seed 12345 with its extend-side piston area at
    +2.35 tolerances, legitimately pushes two estimates just past their 95 % bounds.)"""
    unit, cal = unit_b
    _check_unit(unit, cal, at_least=3, misses=1)
    assert cal.determination_["bulk_modulus"] != "determined"  # +-5 % dead volume: only beta / V is seen


def test_ten_starts_over_the_tolerance_box_reach_one_optimum(unit_a):
    """Closed-loop problem on 1 s windows of three runs, started from ten points of a Latin hypercube over
    +-2.5 tolerances: at least nine end within a tenth of the optimum's 95 % interval of each other."""
    from scipy.stats import qmc

    unit, _ = unit_a
    runs = toy_campaign(unit, seed=2, duration=1.0)[:3]
    names = ("valve_gain", "spool_natural_frequency", "valve_area_gradient", "bulk_modulus", "leak_gap",
             "coulomb_friction")
    space = parameter_space(NOMINAL, names)
    dae = full_dae(MODEL, ("rod_position", "delta_p", "spool_position"))
    exps = []
    for run in runs:
        U = run.matrix(dae.input_names)
        exps.append(Experiment(run, U, run.matrix(dae.output_names), (lambda p, U=U: MODEL.initial_state(
            NOMINAL.replace(**dict(zip(NOMINAL.names, p, strict=True))), U[0])[0]), 1))
    prob = MultiExperimentProblem(dae, exps, space, NOMINAL.values, method="fixed", nuisance="none",
                                  scales=np.array([2e-6, 2e4, 2e-7]))
    lo, hi = prob.bounds()
    starts = qmc.scale(qmc.LatinHypercube(d=len(names), seed=np.random.default_rng(4)).random(10),
                       -2.5 * np.ones(len(names)), 2.5 * np.ones(len(names)))
    ends = [solve_pass(prob, s, strict=False).x for s in starts]  # as each pass of the Calibrator
    best = min(ends, key=lambda x: float(np.sum(prob.residuals(x)[0] ** 2)))
    r, J = prob.residuals(best, True)
    half = 1.96 * analyse(J, r, prob.segments, space, best).std_tolerances
    same = [np.all(np.abs(e - best) <= 0.1 * half) for e in ends]
    assert sum(same) >= 9


def test_parameters_not_determined_keep_their_nominal_value_unless_asked(unit_b):
    """The mass and the bulk modulus of unit B are not determined (the dead volume and the unestimated areas
    push them more than the runs pin them): the calibrated table keeps their nominal values, the determined
    ones get their estimates; with undetermined_value="estimate" every one gets its estimate."""
    unit, cal = unit_b
    verdict = cal.determination_
    assert verdict["mass"] == "not determined" and verdict["leak_gap"] == "determined"
    table = cal.calibrated_table_
    for p in cal.parameters_:
        held = table.values[table.names.index(p.name)]
        expect = p.nominal if p.determination == "not determined" else p.estimate
        assert held == p.used_value == expect, p.name
    assert any("mass: not determined" in w for w in cal.warnings_)
    runs = toy_campaign(unit, seed=7, serial="TOY-2")
    other = Calibrator(model=MODEL, table=NOMINAL, holdout=[runs[-1].name], undetermined_value="estimate",
                       stages=(), window=WindowSpec(rate_hz=100.0, start_s=0.0, lengths_s=(1.0,), burn_in_s=0.0),
                       integrator=IntegratorOptions(rtol=1e-9, atol=1e-10)).fit(runs)
    for p in other.parameters_:
        assert p.used_value == p.estimate
    assert other.calibrated_table_.values[NOMINAL.names.index("mass")] != NOMINAL.values[
        NOMINAL.names.index("mass")]


def test_the_start_table_sets_the_starting_values_and_out_of_box_starts_are_clipped(unit_a):
    """The estimated parameters start at the table's values: one closed-loop iteration from unit A's own values
    ends at a lower cost than one from nominal; a start 10 tolerances out is clipped to the box, with a warning."""
    from identification.solver import NotConvergedError

    unit, _ = unit_a
    runs = toy_campaign(unit, seed=2, duration=1.0)
    gap = NOMINAL.names.index("leak_gap")
    far = unit.with_values(np.where(np.arange(len(unit.values)) == gap,
                                    NOMINAL.values[gap] + 10.0 * NOMINAL.sigma[gap], unit.values))

    def one_iteration(table) -> tuple[float, list[str]]:
        lines: list[str] = []
        cal = Calibrator(model=MODEL, table=table, holdout=[runs[-1].name], stages=(), max_iter=1,
                         accurate_steps=0, consider=False, log=lines.append,
                         window=WindowSpec(rate_hz=100.0, start_s=0.0, lengths_s=(1.0,), burn_in_s=0.0))
        try:
            return cal.fit(runs).solver_result_.cost, lines
        except NotConvergedError as err:  # one iteration may not meet the convergence test: its cost counts
            return err.cost, lines

    (truth_cost, truth_log), (nominal_cost, nominal_log), (_, far_log) = map(one_iteration, (unit, NOMINAL, far))
    assert truth_cost < nominal_cost
    start = next(line for line in truth_log if line.startswith("start: "))
    d = (unit.values[gap] - NOMINAL.values[gap]) / NOMINAL.sigma[gap]
    assert f"leak_gap={d:+.3g}" in start
    assert not any(line.startswith("start: ") for line in nominal_log)
    assert any("leak_gap: the start value lies +10 tolerances from nominal, outside the bounds; started at +4"
               in line for line in far_log)


# --- bad input ---------------------------------------------------------------------------------------------

def test_runs_of_two_units_are_refused():
    a = toy_campaign(NOMINAL, seed=1, duration=0.2)[:2]
    b = toy_campaign(NOMINAL, seed=2, duration=0.2, serial="TOY-2")[:1]
    with pytest.raises(BadInputError, match=r"^s300_l0: is from unit 'TOY-2' but s300_l0 is from unit 'TOY-1'; "
                                            r"fit one unit at a time$"):
        Calibrator(model=MODEL, table=NOMINAL).check(a + b)


def test_an_unknown_parameter_is_refused():
    with pytest.raises(BadInputError, match=r"^params: unknown parameter 'leak_gapp'"):
        Calibrator(model=MODEL, table=NOMINAL, params=["leak_gapp"]).check(toy_campaign(NOMINAL, 1, 0.2))


def test_a_run_missing_a_channel_the_stage_needs_is_refused():
    runs = toy_campaign(NOMINAL, 1, 0.2)
    cut = RunData(runs[0].name, runs[0].time, {k: v for k, v in runs[0].channels.items()
                                               if k != "spool_position"}, runs[0].metadata)
    with pytest.raises(BadInputError, match=r"^s300_l0: has no channel 'spool_position', which the servo-valve "
                                            r"stage needs$"):
        Calibrator(model=MODEL, table=NOMINAL).check([cut] + runs[1:])
