"""The integrators against each other: scipy Radau (independent) vs CasADi CVODES/IDAS, fixed step vs CVODES.

The same model is integrated by `scipy.integrate.solve_ivp(method="Radau")` at tight tolerance (its own
Newton/collocation code, only the right-hand side comes from CasADi) and by the SUNDIALS integrators; they must
agree to 1e-4 of each signal's range on positions and pressures. Short runs keep the suite fast.
"""

import numpy as np
import pytest

from bench_data.errors import BadInputError, ComputationError
from workbench.model.ehsa import default_model
from workbench.simulation.inputs import InputSignals
from workbench.simulation.scenarios import builtin_scenario, half_stroke
from workbench.simulation.simulate import simulate

SIGNALS = ("rod_position", "spool_position", "p1", "p2")


@pytest.fixture(scope="module")
def setup():
    from workbench.model.parameters import ParameterSet

    params = ParameterSet.nominal()
    return default_model(), params


def _rel_error(a, b, name):
    span = np.ptp(b[name]) or np.max(np.abs(b[name]))
    return float(np.max(np.abs(a[name] - b[name])) / span)


@pytest.fixture(scope="module")
def sine_runs(setup):
    model, params = setup
    # 0.2 s of a 1 Hz sine from rest: the loop's start-up transient, both flow directions through the valve.
    scen = builtin_scenario("sine", 0.2, half_stroke=half_stroke(params))
    grid = np.linspace(0.0, 0.2, 201)
    # The model's own ODE form in the virtual machine (not the compiled one CVODES uses): independent paths.
    radau = simulate(model, params, scen, method="scipy-radau", rtol=1e-8, atol=1e-11, grid=grid, compile_c=False)
    return scen, grid, radau


@pytest.mark.parametrize("method", ["cvodes", "idas", "ida", "scipy-odeint"])
def test_each_integrator_agrees_with_scipy_radau_to_1e_4_on_positions_and_pressures(setup, sine_runs, method):
    model, params = setup
    scen, grid, radau = sine_runs
    res = simulate(model, params, scen, method=method, rtol=1e-8, grid=grid)
    if method == "ida":  # the direct driver really ran (the test environment has gcc and scikit-sundae)
        assert res.stats["engine"] == "sundials-ida"
    assert np.ptp(radau["rod_position"]) > 1e-4  # the rod really moved (> 0.1 mm)
    for name in SIGNALS:
        assert _rel_error(res, radau, name) < 1e-4, name


@pytest.mark.parametrize("scheme", ["sdirk2", "trapezoid"])
def test_fixed_step_converges_at_second_order_and_is_within_1e_4_at_0_25_ms(setup, sine_runs, monkeypatch,
                                                                          scheme):
    """Both schemes are second order: halving the step from 0.25 ms must cut the error ~4x (measured 4-5x on
    this model), and 0.25 ms (the default step) must be within 1e-4 of each signal's range on rod position and
    the chamber pressures (measured ~1e-5). Run without compilation to keep the suite fast (same numbers)."""
    monkeypatch.setenv("WORKBENCH_NO_JIT", "1")
    model, params = setup
    scen, grid, radau = sine_runs
    errs = []
    for h in (2.5e-4, 1.25e-4):
        res = simulate(model, params, scen, method="fixed", step=h, grid=grid, scheme=scheme)
        assert res.stats["max_newton_update"] < 1e-2  # the two simplified-Newton iterations converge
        errs.append(max(_rel_error(res, radau, n) for n in ("rod_position", "p1", "p2")))
    assert errs[0] < 1e-4
    assert 3.0 < errs[0] / errs[1] < 6.0


@pytest.mark.parametrize(("method", "rtol"), [("fixed", 1e-9), ("idas", 1e-6), ("cvodes", 1e-6), ("ida", 1e-6)])
def test_without_a_compiler_the_same_numbers_come_out(setup, monkeypatch, method, rtol):
    """Compiled C and CasADi's virtual machine evaluate the same equations: the fixed step agrees to rounding,
    IDAS and CVODES (whose step sequences rounding can change; compiled CVODES eliminates z with another Newton
    rootfinder) to well within their tolerance (run at 1e-9). Without a compiler "ida" falls back to CasADi's
    IDAS: another implementation of the same method, also within the tolerance."""
    model, params = setup
    scen = builtin_scenario("step", 0.15, half_stroke=half_stroke(params))
    grid = np.linspace(0.0, 0.15, 151)
    compiled = simulate(model, params, scen, method=method, grid=grid, rtol=1e-9)
    monkeypatch.setenv("WORKBENCH_NO_JIT", "1")
    plain = simulate(model, params, scen, method=method, grid=grid, rtol=1e-9)
    assert compiled.stats["compiled"] is True and plain.stats["compiled"] is False
    for name in SIGNALS:
        span = np.ptp(plain[name]) or 1.0
        assert np.max(np.abs(plain[name] - compiled[name])) <= rtol * span, name


def test_outputs_are_on_the_user_grid_and_follow_the_inputs(setup):
    model, params = setup
    grid = np.array([0.0, 0.003, 0.01, 0.0105, 0.02])
    sig = InputSignals(np.array([0.0, 0.02]), {"load_force": np.array([0.0, 2000.0])})
    res = simulate(model, params, sig, method="idas", grid=grid)
    np.testing.assert_array_equal(res.time, grid)
    np.testing.assert_allclose(res["load_force"], grid / 0.02 * 2000.0, rtol=1e-12, atol=1e-9)
    assert res["supply_pressure"][0] == pytest.approx(345e5 + 101325.0)  # the default: 345 bar gauge


@pytest.mark.parametrize(("method", "message"), [
    ("cvodes", 'cvodes failed: CVode returned "CV_TOO_MUCH_WORK". Consult CVODES documentation.'),
    ("idas", 'idas failed: IDASolve returned "IDA_TOO_MUCH_WORK". Consult IDAS documentation.'),
])
def test_integrator_failure_is_a_computation_error_with_the_solver_message(setup, method, message):
    from workbench.simulation.integrators import run_sundials

    model, params = setup
    sig = builtin_scenario("step", 0.2, half_stroke=half_stroke(params)).inputs()
    grid = np.linspace(0.0, 0.2, 201)
    x0, z0 = model.initial_state(params, sig.sample(grid[:1], model.input_names)[:, 0])
    with pytest.raises(ComputationError) as err:
        run_sundials(model, params.values, sig, grid, x0, z0, method=method, max_num_steps=3)
    assert str(err.value) == message + " (max_num_steps reached within one output interval: raise it or " \
                                       "loosen the tolerance)"


def test_direct_ida_failure_names_the_flag_the_time_and_what_to_do(setup):
    from workbench.simulation.ida import run_ida

    model, params = setup
    sig = builtin_scenario("step", 0.2, half_stroke=half_stroke(params)).inputs()
    grid = np.linspace(0.0, 0.2, 201)
    x0, z0 = model.initial_state(params, sig.sample(grid[:1], model.input_names)[:, 0])
    with pytest.raises(ComputationError) as err:
        run_ida(model, params.values, sig, grid, x0, z0, max_num_steps=3)
    assert str(err.value) == ("ida failed at t = 0 s: IDA_TOO_MUCH_WORK (max_num_steps reached within one output "
                              "interval: raise it or loosen the tolerance)")


def test_direct_ida_agrees_with_casadi_idas_with_several_inputs_moving(setup):
    """The direct driver evaluates the inputs' spline in C (`InputSignals.piecewise_cubic`), CasADi's IDAS by
    its B-spline node: with the command, the load force and the supply pressure all varying, both integrate the
    same DAE to within their tolerance (rtol 1e-9) on every signal, the leak flow (z) included."""
    model, params = setup
    t = np.linspace(0.0, 0.3, 601)
    sig = InputSignals(t, {"position_command": 0.004 * np.sin(2 * np.pi * 3 * t),
                           "load_force": 2.0e4 * t / 0.3,
                           "supply_pressure": 300e5 + 40e5 * np.cos(2 * np.pi * 2 * t)})
    grid = np.linspace(0.0, 0.3, 301)
    direct = simulate(model, params, sig, method="ida", rtol=1e-9, atol=1e-11, grid=grid)
    casadi = simulate(model, params, sig, method="idas", rtol=1e-9, atol=1e-11, grid=grid)
    assert direct.stats["engine"] == "sundials-ida" and direct.stats["nsteps"] > 0
    for name in (*SIGNALS, "leak_flow", "b_p1"):
        span = np.ptp(casadi[name]) or 1.0
        assert np.max(np.abs(direct[name] - casadi[name])) <= 1e-6 * span, name


def test_direct_ida_runs_in_threads_at_once_give_the_sequential_results(setup):
    """ctypes releases the GIL during the C call: two threads in the driver at the same time must not share any
    state there, so each gets exactly its sequential result. (Only the driver: the initial-state solve and the
    outputs are CasADi calls that are not safe to run in threads at once, measured.)"""
    from concurrent.futures import ThreadPoolExecutor

    from workbench.simulation.ida import run_ida

    model, params = setup
    cases = []
    for name in ("step", "sine"):
        sig = builtin_scenario(name, 0.1, half_stroke=half_stroke(params)).inputs()
        grid = np.linspace(0.0, 0.1, 101)
        cases.append((sig, grid, *model.initial_state(params, sig.sample(grid[:1], model.input_names)[:, 0])))

    def run(case):
        return run_ida(model, params.values, *case, rtol=1e-7)

    alone = [run(c) for c in cases]
    with ThreadPoolExecutor(2) as pool:
        together = list(pool.map(run, cases * 3))
    for a, b in zip(alone * 3, together, strict=True):
        np.testing.assert_array_equal(a.x, b.x)
        np.testing.assert_array_equal(a.z, b.z)


def test_the_piecewise_cubic_is_the_input_spline():
    """The polynomial form the C driver evaluates reproduces `InputSignals.sample` (the scipy B-spline) between
    and at the knots, holds the end values outside them, and keeps constant inputs constant."""
    t = np.linspace(0.0, 1.0, 41)
    sig = InputSignals(t, {"load_force": np.sin(7 * t) * 1e3, "supply_pressure": 2e7 + 1e6 * t ** 2,
                           "oil_temperature": np.full(t.size, 330.0)})
    names = ("load_force", "oil_temperature", "supply_pressure")
    pp = sig.piecewise_cubic(names)
    assert list(pp.varying) == [0, 2] and pp.constant[1] == 330.0
    tq = np.concatenate([np.random.default_rng(1).uniform(-0.2, 1.2, 500), t])
    clamped = np.clip(tq, pp.breaks[0], pp.breaks[-1])
    i = np.clip(np.searchsorted(pp.breaks, clamped, side="right") - 1, 0, pp.breaks.size - 2)
    s = clamped - pp.breaks[i]
    poly = sum(pp.coef[j, i, :] * s[:, None] ** (3 - j) for j in range(4))
    expected = sig.sample(tq, names)
    np.testing.assert_allclose(poly.T, expected[[0, 2]], rtol=1e-12, atol=1e-9)


def test_odeint_failure_is_a_computation_error_with_its_message(setup):
    model, params = setup
    with pytest.raises(ComputationError) as err:
        simulate(model, params, builtin_scenario("step", 0.01), method="scipy-odeint", rtol=1e-30, atol=1e-30)
    assert str(err.value) == "odeint failed: Illegal input detected (internal error)."


def test_unknown_method_is_bad_input(setup):
    model, params = setup
    with pytest.raises(BadInputError, match="unknown method 'rk45'"):
        simulate(model, params, builtin_scenario("step", 0.01), method="rk45")


def test_result_converts_to_a_bench_run_with_the_bench_channels_only(setup):
    from bench_data.channels import CHANNELS
    from bench_data.run import REQUIRED_CHANNELS, RunMetadata

    model, params = setup
    res = simulate(model, params, builtin_scenario("step", 0.02), method="idas", rate=500.0)
    run = res.to_bench_run(RunMetadata(test_id="sim-1", stimulus="step"))
    assert set(REQUIRED_CHANNELS) <= set(run.names) <= set(CHANNELS)
    assert "leak_flow" not in run and "b_p1" not in run  # internal signals and EHSA B stay in the result
    np.testing.assert_array_equal(run["p1"], res["p1"])
    assert run.metadata.test_id == "sim-1" and len(run) == 11


def test_compiled_leak_flow_recovery_matches_the_virtual_machine_rootfinder(setup):
    """The ODE-form paths recover z (the leak flows) on the output grid by the compiled fast_newton rootfinder;
    the model's own "newton" rootfinder in the virtual machine must give the same z, and both must solve
    alg = 0 (checked on the model's residual)."""
    import casadi as ca

    from workbench.simulation.integrators import solve_z_on_grid

    model, params = setup
    scen = builtin_scenario("sine", 0.1, half_stroke=half_stroke(params))
    res = simulate(model, params, scen, method="cvodes", rtol=1e-7, rate=1000.0)
    x = np.vstack([res.states[n] for n in model.state_names]) / np.asarray(model.state_scales).reshape(-1, 1)
    u = scen.inputs().sample(res.time, model.input_names)
    z0 = model.initial_state(params, u[:, 0])[1]
    fast = solve_z_on_grid(model, x, u, params.values, z0, compile_c=True)
    plain = solve_z_on_grid(model, x, u, params.values, z0, compile_c=False)
    assert np.ptp(fast[0]) > 0  # the leak flow of EHSA A varies over the run
    np.testing.assert_allclose(fast, plain, rtol=1e-10, atol=1e-12)
    alg = ca.Function("alg", [model.x, model.z, model.u, model.p], [model.alg]).map(x.shape[1])
    assert np.max(np.abs(np.asarray(alg(x, fast, u, params.values)))) < 1e-10


@pytest.mark.parametrize("method", ["idas", "ida", "scipy-lsoda"])
def test_per_state_absolute_tolerances_reach_the_integrator(setup, method):
    """One atol per state: the same value everywhere gives exactly the scalar run; loosening only the jet-pipe
    angle's entry changes the step sequence (the integrator really uses the vector)."""
    model, params = setup
    scen = builtin_scenario("sine", 0.05, half_stroke=half_stroke(params))
    n = model.x.numel() + model.z.numel()
    scalar = simulate(model, params, scen, method=method, rtol=1e-6, atol=1e-7)
    same = simulate(model, params, scen, method=method, rtol=1e-6, atol=np.full(n, 1e-7))
    loose = np.full(n, 1e-7)
    loose[model.state_names.index("theta_jp")] = 1e-2
    looser = simulate(model, params, scen, method=method, rtol=1e-6, atol=loose)
    np.testing.assert_array_equal(same["p1"], scalar["p1"])
    count = "nsteps" if method in ("idas", "ida") else "nfev"
    assert same.stats[count] == scalar.stats[count] and looser.stats[count] != scalar.stats[count]


@pytest.mark.parametrize(("method", "size", "message"), [
    ("cvodes", 34, "atol: per-state absolute tolerances need idas or a scipy method, not cvodes"),
    ("idas", 5, "atol: expected one positive value or 32 (states) or 34 (states and algebraic variables), "
                "got 5"),
    ("ida", 5, "atol: expected one positive value or 32 (states) or 34 (states and algebraic variables), "
               "got 5"),
])
def test_bad_per_state_absolute_tolerances_are_bad_input(setup, method, size, message):
    model, params = setup
    with pytest.raises(BadInputError) as err:
        simulate(model, params, builtin_scenario("step", 0.01), method=method, atol=np.full(size, 1e-7))
    assert f"{err.value.where}: {err.value.what}" == message
