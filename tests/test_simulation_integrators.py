"""The integrators against each other: scipy Radau (independent) vs CasADi CVODES/IDAS, fixed step vs CVODES.

The same model is integrated by `scipy.integrate.solve_ivp(method="Radau")` at tight tolerance (its own
Newton/collocation code, only the right-hand side comes from CasADi) and by the SUNDIALS integrators; they must
agree to 1e-4 of each signal's range on positions and pressures. Short runs keep the suite fast.
"""

import numpy as np
import pytest

from bench_data.errors import BadInputError, ComputationError
from workbench.simulation.inputs import InputSignals
from workbench.simulation.scenarios import builtin_scenario
from workbench.simulation.setup import default_model, half_stroke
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
    # A sine and a step on top of each other: both directions of flow, a fast edge, 0.3 s.
    scen = builtin_scenario("sine", 0.3, half_stroke=half_stroke(params))
    grid = np.linspace(0.0, 0.3, 301)
    radau = simulate(model, params, scen, method="scipy-radau", rtol=1e-9, atol=1e-12, grid=grid)
    return scen, grid, radau


@pytest.mark.parametrize("method", ["cvodes", "idas"])
def test_sundials_agrees_with_scipy_radau_to_1e_4_on_positions_and_pressures(setup, sine_runs, method):
    model, params = setup
    scen, grid, radau = sine_runs
    res = simulate(model, params, scen, method=method, rtol=1e-8, grid=grid)
    assert np.ptp(radau["rod_position"]) > 1e-4  # the rod really moved (> 0.1 mm)
    for name in SIGNALS:
        assert _rel_error(res, radau, name) < 1e-4, name


def test_fixed_step_sdirk2_agrees_with_cvodes_within_its_stated_accuracy(setup, sine_runs):
    """SDIRK2 is second order: halving the step must cut the error ~4x, and 0.25 ms must be within 1e-3."""
    model, params = setup
    scen, grid, radau = sine_runs
    errs = []
    for h in (5e-4, 2.5e-4):
        res = simulate(model, params, scen, method="fixed", step=h, grid=grid)
        assert res.stats["max_newton_update"] < 1e-3  # the fixed Newton iterations converged
        errs.append(max(_rel_error(res, radau, n) for n in ("rod_position", "p1", "p2")))
    assert errs[1] < 1e-3
    assert 2.5 < errs[0] / errs[1] < 6.0  # order 2 (4x), with slack for the smoothed non-linearities


def test_fixed_step_without_a_compiler_gives_the_same_numbers(setup, monkeypatch):
    model, params = setup
    scen = builtin_scenario("step", 0.02, half_stroke=half_stroke(params))
    grid = np.linspace(0.0, 0.02, 21)
    compiled = simulate(model, params, scen, method="fixed", grid=grid)
    monkeypatch.setenv("WORKBENCH_NO_JIT", "1")
    plain = simulate(model, params, scen, method="fixed", grid=grid)
    assert plain.stats["compiled"] is False
    for name in SIGNALS:
        np.testing.assert_allclose(plain[name], compiled[name], rtol=1e-9, atol=1e-12)


def test_outputs_are_on_the_user_grid_and_follow_the_inputs(setup):
    model, params = setup
    grid = np.array([0.0, 0.003, 0.01, 0.0105, 0.02])
    sig = InputSignals(np.array([0.0, 0.02]), {"load_force": np.array([0.0, 2000.0])})
    res = simulate(model, params, sig, method="idas", grid=grid)
    np.testing.assert_array_equal(res.time, grid)
    np.testing.assert_allclose(res["load_force"], grid / 0.02 * 2000.0, rtol=1e-12)
    assert res["supply_pressure"][0] == pytest.approx(345e5)


def test_integrator_failure_is_a_computation_error_with_the_solver_message(setup):
    model, params = setup
    scen = builtin_scenario("step", 0.05, half_stroke=half_stroke(params))
    with pytest.raises(ComputationError) as err:
        _too_few_steps(model, params, scen)
    assert str(err.value).startswith("cvodes failed: ")
    assert "CV_TOO_MUCH_WORK" in str(err.value)  # SUNDIALS: max_num_steps reached


def _too_few_steps(model, params, scen):
    from workbench.simulation.integrators import run_sundials

    grid = np.linspace(0.0, 0.05, 3)
    u0 = scen.inputs().sample(grid[:1], model.input_names)[:, 0]
    x0, z0 = model.initial_state(params, u0)
    run_sundials(model, params.values, scen.inputs(), grid, np.asarray(x0), np.asarray(z0), method="cvodes",
                 max_num_steps=5)


def test_unknown_method_is_bad_input(setup):
    model, params = setup
    with pytest.raises(BadInputError, match="unknown method 'rk45'"):
        simulate(model, params, builtin_scenario("step", 0.01), method="rk45")
