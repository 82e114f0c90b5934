"""The numerics behind the calibration's speed (issue 14 item 5), each against an independent path.

- plain simulations of the closed loop run on the compiled IDA driver; they agree with CasADi's IDAS on the same
  DAE, inputs (first-order hold) and tolerances to the integration tolerance;
- the sensitivity scale is an input of the simulator: one simulator serves every scaling of its directions,
  and a scaled Jacobian is the unit one times the scale;
- simulators and reduced DAEs are built once per structure and reused.
"""

from pathlib import Path

import numpy as np
import pytest

from identification.calibrator import Calibrator
from identification.data import read_runs
from identification.problem import consistent_alg
from identification.simulator import Simulator, cached_simulator, reduce_dae
from identification.stages import default_stages, experiments
from workbench.simulation.ida import ida_available

RUN = Path(__file__).resolve().parent.parent / "bench_data" / "reference" / "run_01_s085_l30_q0p00.parquet"


@pytest.fixture(scope="module")
def closed_loop():
    runs = read_runs([str(RUN)])
    ctx, model, table = Calibrator(threads=1).stage_context(runs)
    stage = default_stages(model, (1.0,))[-1]
    dae = reduce_dae(model, stage.forced, stage.outputs)
    e = experiments(dae, runs, ctx, 1.0)[0]
    p = ctx.base_params
    x0 = e.x0(p)
    z0 = consistent_alg(dae, x0, e.U[0], p, np.zeros(dae.nz))
    return model, dae, e, p, x0, z0, ctx.x_scale(dae)


@pytest.mark.skipif(not ida_available(), reason="the IDA driver needs a C compiler and scikit-sundae")
def test_the_ida_driver_reproduces_casadis_idas_on_the_closed_loop(closed_loop):
    _, dae, e, p, x0, z0, xs = closed_loop
    sim = Simulator(dae, len(e.U), e.run.dt, [], method="idas", x_scale=xs, compile=True)
    assert sim._ida is not None  # the driver path is taken
    fast = sim.simulate(x0, z0, p, e.U)
    ref = Simulator(dae, len(e.U), e.run.dt, [], method="idas", x_scale=xs, compile=False).simulate(
        x0, z0, p, e.U)  # CasADi's IDAS, no driver
    span = np.ptp(ref, axis=0)
    # both at rtol 1e-7: measured 1e-4 of a channel's range at most (delta_p), 1e-8..1e-5 on the others
    assert np.max(np.abs(fast - ref) / span) < 1e-3
    assert np.max(np.abs(fast - ref) / span) > 0.0  # two integrators, not one path twice


def test_a_scaled_jacobian_is_the_unit_one_times_the_scale(closed_loop):
    _, dae, e, p, x0, z0, xs = closed_loop
    names = ("h_leak", "bulk_modulus_ref")
    from workbench.model import ParameterSet

    nominal = ParameterSet.nominal()
    sens = [list(nominal.names).index(n) for n in names]
    scale = np.array([5e-7, 5e7])  # the two tolerances: sensitivities per tolerance
    n = 200
    sim = Simulator(dae, n, e.run.dt, sens, method="fixed", x_scale=xs, compile=False)
    _, J1 = sim.jacobian(x0, z0, p, e.U[:n], np.ones(2))
    _, Js = sim.jacobian(x0, z0, p, e.U[:n], scale)
    np.testing.assert_allclose(Js, J1 * scale, rtol=1e-12, atol=0.0)
    # and against central differences in the scaled directions (the derivative is the real one)
    k = 0
    dp = np.zeros_like(p)
    dp[sens[k]] = 1e-3 * scale[k]
    fd = (sim.simulate(x0, z0, p + dp, e.U[:n]) - sim.simulate(x0, z0, p - dp, e.U[:n])) / 2e-3
    col = Js[:, k].reshape(len(dae.output_names), n).T
    assert np.max(np.abs(col - fd)) <= 1e-3 * np.max(np.abs(fd))


def test_simulators_and_reduced_daes_are_built_once_per_structure(closed_loop):
    model, dae, e, _, _, _, xs = closed_loop
    stage = default_stages(model, (1.0,))[-1]
    assert reduce_dae(model, stage.forced, stage.outputs) is dae
    a = cached_simulator(dae, 50, e.run.dt, [3], method="fixed", x_scale=xs, compile=False)
    assert cached_simulator(dae, 50, e.run.dt, [3], method="fixed", x_scale=xs, compile=False) is a
    assert cached_simulator(dae, 60, e.run.dt, [3], method="fixed", x_scale=xs, compile=False) is not a
    assert cached_simulator(dae, 50, e.run.dt, [4], method="fixed", x_scale=xs, compile=False) is not a
