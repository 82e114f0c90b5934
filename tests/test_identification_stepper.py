"""The identification's fixed-step engine runs on the one implicit stepper of `workbench.simulation.stepper`.

- its step equations are the trapezoid's, `xb - xa - h/2 (f(xa) + f(xb)) = 0` and `alg(xb) = 0`, bit for bit;
- its outputs and parameter Jacobian on the toy model equal those saved from the engine's own stepper before it
  was moved (tests/data/identification_fixed_step_before.npz, this repository's machine: exactly; elsewhere to
  rounding);
- the simulation's trapezoid (simplified Newton) and the identification's (full Newton) solve the same
  equations: they agree to the Newton tolerances.

(Measured when the engine moved: the toy calibration of tests/test_identification.py reproduces its estimates
bit for bit; with the simulation's own form of the trapezoid, `x - (x0 + h/2 f0) - h/2 f`, which differs by one
rounding, its estimates moved by up to 1.5e-4 relative: the staged fit amplifies rounding, so the form is kept.)
"""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from bench_data.errors import BadInputError
from identification.simulator import Simulator, full_dae
from tests.toy_model import ToyParameters, bench_stimulus, build_toy_model
from workbench.simulation.stepper import dirk_functions, step_residual

MODEL = build_toy_model()
NOMINAL = ToyParameters.nominal()
SAVED = Path(__file__).resolve().parent / "data" / "identification_fixed_step_before.npz"


def test_the_step_equations_are_the_trapezoid_written_out():
    nx, nz, nu, npar = 3, 1, 2, 2
    x, z, u, p = ca.SX.sym("x", nx), ca.SX.sym("z", nz), ca.SX.sym("u", nu), ca.SX.sym("p", npar)
    ode = ca.Function("ode", [x, z, u, p], [ca.vertcat(-p[0] * x[0] + u[0] * z[0], x[0] * x[1] - u[1],
                                                       ca.sin(x[2]) + p[1] * z[0] ** 2)])
    alg = ca.Function("alg", [x, z, u, p], [z[0] ** 3 + z[0] - x[0] * u[1]])
    wa, wb = ca.SX.sym("wa", nx + nz), ca.SX.sym("wb", nx + nz)
    ua, ub = ca.SX.sym("ua", nu), ca.SX.sym("ub", nu)
    h = 2.5e-4
    ours = ca.Function("r", [wb, wa, ua, ub, p], [step_residual(ode, alg, nx, wa, ua, wb, ub, p, h)])
    fa, fb = ode(wa[:nx], wa[nx:], ua, p), ode(wb[:nx], wb[nx:], ub, p)
    written = ca.vertcat(wb[:nx] - wa[:nx] - 0.5 * h * (fa + fb), alg(wb[:nx], wb[nx:], ub, p))
    ref = ca.Function("ref", [wb, wa, ua, ub, p], [written])
    rng = np.random.default_rng(3)
    for _ in range(20):
        args = [rng.standard_normal(k) for k in (nx + nz, nx + nz, nu, nu, npar)]
        assert np.array_equal(np.asarray(ours(*args)), np.asarray(ref(*args)))
    with pytest.raises(BadInputError, match=r"^scheme: 'sdirk2' has more than one implicit stage$"):
        step_residual(ode, alg, nx, wa, ua, wb, ub, p, h, "sdirk2")
    with pytest.raises(BadInputError, match=r"^scheme: unknown fixed-step scheme 'rk4'"):
        step_residual(ode, alg, nx, wa, ua, wb, ub, p, h, "rk4")


def _toy_case():
    st = bench_stimulus(0.4, 500.0, 300e5, 2e4)
    U = np.column_stack([st[n] for n in MODEL.input_names])
    x0, _ = MODEL.initial_state(NOMINAL, U[0])
    dae = full_dae(MODEL, ("rod_position", "delta_p", "spool_position"))
    return dae, U, x0, np.array(list(MODEL.integrator_state_scale.values()))


def test_the_fixed_step_engine_reproduces_its_saved_outputs_and_jacobian():
    dae, U, x0, xs = _toy_case()
    sim = Simulator(dae, len(U), 1 / 500, [5, 8], method="fixed", x_scale=xs, substeps=4, compile=False,
                    average=5, sens_scale=np.array([7e7, 1.5e-6]))
    saved = np.load(SAVED)
    Y, J = sim.jacobian(x0, np.zeros(1), NOMINAL.values, U)
    np.testing.assert_allclose(sim.simulate(x0, np.zeros(1), NOMINAL.values, U), saved["sim"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(Y, saved["Y"], rtol=1e-12, atol=0)
    np.testing.assert_allclose(J, saved["J"], rtol=1e-10, atol=1e-12 * np.abs(saved["J"]).max())


def test_the_simulation_s_trapezoid_solves_the_same_equations():
    """One 1 ms sample of four trapezoid steps from the toy's steady state under a command step, by the
    simulation's stepper (simplified Newton, 2 iterations per step, unscaled states) and by the identification's
    engine (full Newton to 1e-10 on states scaled to O(1)): the same discrete solution (measured 4e-14 relative;
    implicit Euler instead differs by 90 %)."""
    dae, U, x0, xs = _toy_case()
    u0 = U[0].copy()
    u1 = u0.copy()
    u1[0] += 1e-3  # a 1 mm command step over the sample
    sim = Simulator(dae, 2, 1e-3, [], method="fixed", x_scale=xs, substeps=4, compile=False)
    y_ident = sim.simulate(x0, np.zeros(1), NOMINAL.values, np.vstack([u0, u1]))[1]

    class Scaled:  # the toy in the simulation's conventions: f_ode, f_alg on O(1) states
        x, z, u, p = MODEL.x, MODEL.z, MODEL.u, MODEL.p
        f_ode = ca.Function("f_ode", [x, z, u, p], [MODEL.ode])
        f_alg = ca.Function("f_alg", [x, z, u, p], [MODEL.alg])

    factor, step = dirk_functions(Scaled, 2.5e-4, "trapezoid", newton_iterations=6)
    from identification.simulator import consistent_alg

    z0 = consistent_alg(dae, x0, u0, NOMINAL.values, np.zeros(1))
    w = np.concatenate([x0, z0])
    for k in range(4):
        a, b = u0 + (u1 - u0) * k / 4, u0 + (u1 - u0) * (k + 1) / 4
        w = np.asarray(step(w, a, b, NOMINAL.values, *factor(w, a, NOMINAL.values))[0]).ravel()
    fy = ca.Function("fy", [dae.x, dae.z, dae.u, dae.p], [dae.y])
    y_sim = np.asarray(fy(w[: dae.nx], w[dae.nx:], u1, NOMINAL.values)).ravel()
    np.testing.assert_allclose(y_sim, y_ident, rtol=1e-10, atol=1e-14)
    assert not np.allclose(y_sim, np.asarray(fy(x0, z0, u0, NOMINAL.values)).ravel(), rtol=1e-5)  # it moved
