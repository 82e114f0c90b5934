"""Integrators of the EHSA DAE on a user time grid, all driven by the same smooth input functions.

Every path evaluates the inputs as `InputSignals.function` (a cubic B-spline through the knots, `inputs.py`).
The fastest path, SUNDIALS IDA driven from C on the generated residual (`simulate`'s default "ida"), lives in
`ida.py`; the ones here go through CasADi's integrator and function interfaces or scipy.

- `run_sundials(..., method="idas")`: IDAS on the DAE (x, z) directly.
- `run_sundials(..., method="cvodes")`: CVODES on the model's ODE form (z eliminated by a rootfinder).
  The inputs enter the right-hand side as functions of time, so the integrator steps across output times and
  interpolates its output (no integrator controls: with piecewise-constant controls CasADi stops and restarts
  SUNDIALS at every output time, which cost more than one step per millisecond, measured). The residual and
  Jacobian are compiled to C when a compiler is present (for CVODES with z eliminated by `fast_newton`, which,
  unlike the model's "newton" rootfinder, has C code generation).
- `run_fixed_step`: an L-stable SDIRK2 (or trapezoid / implicit Euler) step of the DAE (`stepper.py`) with a
  fixed number of simplified-Newton iterations, compiled to C when a compiler is present (`compile.py`), chained
  over the grid with `mapaccum`.
- `run_scipy`: `scipy.integrate.solve_ivp` (or `odeint`) on the ODE form, right-hand side and Jacobian
  evaluated through CasADi Functions (`Function.buffer`), the independent cross-check and the benchmark baseline.

Their speed and accuracy on the 60 s bench sequence are measured by `benchmarks/bench_simulation.py` (figures
in `benchmarks/RESULTS.md`, not here, so they cannot go stale).

Every runner returns a `Trajectory` (x and z on the grid); `simulate.py` turns it into outputs.
"""

from __future__ import annotations

import re
import time
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from bench_data.errors import BadInputError, ComputationError
from workbench.simulation.compile import CHUNK, c_compiler, compile_functions, evaluate, evaluate_columns
from workbench.simulation.inputs import InputSignals
from workbench.simulation.stepper import dirk_functions

SUNDIALS_METHODS = ("cvodes", "idas")
#: Compiled Functions per (model id, ...): code generation costs seconds, so it is done once per process.
_COMPILED: dict[tuple, tuple] = {}
SCIPY_METHODS = ("Radau", "BDF", "LSODA", "odeint")


@dataclass(frozen=True)
class Trajectory:
    """States (nx, N) and algebraic variables (nz, N) at the grid times (N,), with solver statistics."""

    time: np.ndarray
    x: np.ndarray
    z: np.ndarray
    stats: Mapping[str, Any] = field(default_factory=dict)


# ----------------------------------------------------------------------------------------------------------------
# Shared pieces


def algebraic_solver(model) -> ca.Function | None:
    """Function (z_guess, x, u, p) -> z solving alg = 0 by Newton, or None when the model has no z."""
    nz = model.z.numel()
    if nz == 0:
        return None
    g = ca.Function("g_alg", [model.z, model.x, model.u, model.p], [model.alg])
    return ca.rootfinder("z_of_x", "newton", g, {"abstol": 1e-14, "max_iter": 50, "error_on_fail": False})


def ode_rhs(model) -> ca.Function:
    """Function (x, u, p) -> dx/dt of the ODE form (z eliminated), SX when the model has no z."""
    if model.z.numel() == 0:
        return ca.Function("rhs", [model.x, model.u, model.p], [model.ode])
    d = model.ode_form()
    f = ca.Function("ode_form", [d["x"], d["p"]], [d["ode"]])
    x = ca.MX.sym("x", model.x.numel())
    u = ca.MX.sym("u", model.u.numel())
    p = ca.MX.sym("p", model.p.numel())
    return ca.Function("rhs", [x, u, p], [f(x, ca.vertcat(p, u))])


def solve_z_on_grid(model, x: np.ndarray, u: np.ndarray, pvals: np.ndarray, z0: np.ndarray,
                    compile_c: bool = False) -> np.ndarray:
    """z at every column of x (states) and u (inputs), each solved from alg = 0 starting at z0.

    compile_c: by the compiled `fast_newton` rootfinder the compiled ODE form uses (`_compiled_z`, the same C
    code path as the right-hand side: ~20x faster than the model's "newton" rootfinder in the virtual machine on
    60000 columns, measured); else by that "newton" rootfinder (the most independent cross-check).
    """
    solver = _compiled_z(model) if compile_c and c_compiler() is not None else algebraic_solver(model)
    if solver is None:
        return np.zeros((0, x.shape[1]))
    guess = np.asarray(z0, dtype=float).reshape(-1, 1)
    return evaluate_columns(solver, x.shape[1], guess, x, u, np.asarray(pvals, dtype=float).reshape(-1, 1))[0]


def _error_line(err: Exception) -> str:
    """The informative line of a CasADi/SUNDIALS error (its last non-empty line, without source locations)."""
    lines = [re.sub(r"\s*\[?\.\.\./casadi/\S+\]?", "", line).strip() for line in str(err).splitlines()]
    lines = [line for line in lines if line]
    return lines[-1] if lines else type(err).__name__


# ----------------------------------------------------------------------------------------------------------------
# SUNDIALS: CVODES and IDAS


#: What a SUNDIALS return flag means for the user (appended to the error line).
#: Keyed by the flag name without its CV_/IDA_ prefix (ERR_FAIL also matches CVODES's ERR_FAILURE); the direct
#: IDA driver (`ida.py`) words its flags with the same table.
SUNDIALS_HINTS = {
    "TOO_MUCH_WORK": "max_num_steps reached within one output interval: raise it or loosen the tolerance",
    "TOO_MUCH_ACC": "tolerance below machine precision: loosen rtol/atol",
    "ERR_FAIL": "error test failed repeatedly: an input step too sharp for the model, or a singularity",
    "CONV_FAIL": "Newton failed repeatedly: an inconsistent initial state or a singularity",
}


def _dae_function(model, method: str) -> tuple[ca.Function, bool]:
    """(Function (x, z, p, u) -> (ode, alg), True) for IDAS on the DAE, else ((x, u, p) -> ode, False)."""
    if method == "idas" and model.z.numel() > 0:
        fn = ca.Function("ehsa_dae", [model.x, model.z, model.p, model.u], [model.ode, model.alg],
                         ["x", "z", "p", "u"], ["ode", "alg"])
        return fn, True
    return ode_rhs(model), False


def _fast_z(model) -> ca.Function:
    """Function (z_guess, x, u, p) -> z solving alg = 0 by CasADi's `fast_newton` rootfinder, which has C code
    generation (the model's "newton" rootfinder has none): the Newton iteration runs to 1e-12 or 50 iterations."""
    g = ca.Function("g_alg", [model.z, model.x, model.u, model.p], [model.alg])
    return ca.rootfinder("z_fast", "fast_newton", g, {"abstol": 1e-12, "max_iter": 50})


def _codegen_ode_form(model) -> ca.Function:
    """(x, u, p) -> dx/dt with z eliminated by `_fast_z`. Same equations as the model's `ode_form`; the Newton
    iteration starts at z = 0 (the scaled leak flows are O(1)). Only for compiling CVODES's ODE."""
    rf = _fast_z(model)
    x, u, p = (ca.MX.sym(n, s.numel()) for n, s in (("x", model.x), ("u", model.u), ("p", model.p)))
    z = rf(ca.DM.zeros(model.z.numel()), x, u, p)
    return ca.Function("ehsa_ode", [x, u, p], [model.f_ode(x, z, u, p)], ["x", "u", "p"], ["ode"])


def _compiled_z(model) -> ca.Function | None:
    """`_fast_z` compiled to C (the z recovery on the output grid of the ODE-form paths), None without z.
    Cached per model; the virtual-machine rootfinder when compilation fails."""
    if model.z.numel() == 0:
        return None
    key = (id(model), "z")
    if key not in _COMPILED:
        fns, _ = compile_functions([_fast_z(model)])
        _COMPILED[key] = (model, fns[0])
    return _COMPILED[key][1]


def _compiled_dae(model, method: str) -> tuple[ca.Function, bool, bool]:
    """(Function, has z, compiled?): `_dae_function` compiled to C with its Jacobian when a compiler is present
    (the integrator then uses that Jacobian too). Cached per model and method."""
    key = (id(model), method, "dae")
    if key not in _COMPILED:
        fn, has_z = _dae_function(model, method)
        if not has_z and model.z.numel() > 0:
            fn = _codegen_ode_form(model)
        compiled = False
        try:
            (fn_c, _), compiled = compile_functions([fn, fn.jacobian()])
        except RuntimeError:  # e.g. a rootfinder without C code generation: stay in the virtual machine
            compiled = False
        _COMPILED[key] = (model, fn_c if compiled else fn, has_z, compiled)
    _, fn, has_z, compiled = _COMPILED[key]
    return fn, has_z, compiled


def sundials_integrator(model, method: str, signals: InputSignals, t0: float, times: np.ndarray, opts: dict,
                        compile_c: bool = True) -> tuple[ca.Function, bool]:
    """(CasADi integrator from t0 to each of `times`, compiled?) with the inputs as functions of time.

    An external (compiled) Function carries its Jacobian (`jac_<name>` in the same library), so the integrator's
    Jacobian is native code too (less CPU per IDAS step than the virtual machine; `benchmarks/RESULTS.md`).
    """
    if method not in SUNDIALS_METHODS:
        raise BadInputError("method", f"unknown integrator {method!r}")
    if compile_c and c_compiler() is not None:
        fn, has_z, compiled = _compiled_dae(model, method)
    else:
        (fn, has_z), compiled = _dae_function(model, method), False
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", model.x.numel())
    p = ca.MX.sym("p", model.p.numel())
    u = signals.expression(t, model.input_names)
    if has_z:
        z = ca.MX.sym("z", model.z.numel())
        ode, alg = fn(x, z, p, u)
        dae = {"t": t, "x": x, "z": z, "p": p, "ode": ode, "alg": alg}
    else:
        dae = {"t": t, "x": x, "p": p, "ode": fn(x, u, p)}
    integ = ca.integrator("ehsa_" + method, method, dae, float(t0), list(map(float, times)), opts)
    return integ, compiled


def run_sundials(
    model, pvals: np.ndarray, signals: InputSignals, grid: np.ndarray, x0: np.ndarray, z0: np.ndarray,
    *, method: str = "cvodes", rtol: float = 1e-6, atol: float | np.ndarray = 1e-9, max_num_steps: int = 100_000,
    max_step: float | None = None, compile_c: bool = True,
) -> Trajectory:
    """Integrate with CVODES (ODE form) or IDAS (DAE) and return x, z on `grid`.

    atol: one absolute tolerance, or (IDAS only) one per state and algebraic variable (`per_state_atol`)."""
    opts: dict[str, Any] = {"reltol": rtol, "abstol": atol, "max_num_steps": max_num_steps}
    if np.ndim(atol):
        if method != "idas":
            raise BadInputError("atol", f"per-state absolute tolerances need idas or a scipy method, not {method}")
        opts["abstol"], opts["abstolv"] = float(np.min(atol)), per_state_atol(model, atol).tolist()
    if max_step:
        opts["max_step_size"] = max_step
    if method == "idas":
        opts["calc_ic"] = True
    wall = time.perf_counter()
    integ, compiled = sundials_integrator(model, method, signals, grid[0], grid[1:], opts, compile_c)
    build = time.perf_counter() - wall
    has_z = integ.size1_in("z0") > 0
    # The solution goes straight into (n, len(grid)) arrays whose first column is the initial state, through a
    # buffer: a plain call's DM outputs cost ~0.1 s to convert at 60000 x 34, stacking them ~0.05 s (measured).
    x = np.empty((integ.size1_out("xf"), grid.size), order="F")
    z = np.empty((integ.size1_out("zf"), grid.size), order="F")
    x[:, 0], z[:, 0] = np.ravel(x0), np.ravel(z0)[: z.shape[0]]
    try:
        evaluate(integ, x0=x0, p=pvals, z0=z0 if has_z else 0.0, out=[x[:, 1:], z[:, 1:]])
    except RuntimeError as err:
        line = _error_line(err)
        hint = next((f" ({h})" for flag, h in SUNDIALS_HINTS.items() if flag in line), "")
        raise ComputationError(f"{method} failed: {line}{hint}") from None
    solved = time.perf_counter()
    if not has_z:
        z = solve_z_on_grid(model, x, signals.sample(grid, model.input_names), pvals, z0, compiled)
    stats = {k: v for k, v in _solver_stats(integ).items() if isinstance(v, (int, float, str, bool))}
    stats.update(build_time_s=build, integration_time_s=solved - wall - build,
                 z_time_s=time.perf_counter() - solved, rtol=rtol, atol=float(np.min(atol)),
                 atol_per_state=bool(np.ndim(atol)), compiled=compiled)
    return Trajectory(grid, x, z, stats)


def per_state_atol(model, atol: float | np.ndarray) -> np.ndarray:
    """Absolute tolerances of the nx states and then the nz algebraic variables: `atol` itself (nx + nz values),
    the nx given and the smallest of them for z (nx values), or one value for all."""
    nx, nz = model.x.numel(), model.z.numel()
    v = np.ravel(np.asarray(atol, dtype=float))
    if v.size == 1:
        v = np.full(nx + nz, v[0])
    elif v.size == nx:
        v = np.concatenate([v, np.full(nz, v.min())])
    if v.size != nx + nz or not np.all(v > 0):
        raise BadInputError("atol", f"expected one positive value or {nx} (states) or {nx + nz} (states and "
                            f"algebraic variables), got {v.size}")
    return v


def _solver_stats(integ: ca.Function) -> dict:
    """Statistics of a freshly built integrator's one evaluation. A buffer evaluation runs in a memory object of
    its own (not memory 0 of a plain call), so this looks through the memories and keeps the one that ran."""
    found: dict = {}
    for mem in range(8):
        try:
            stats = integ.stats(mem)
        except RuntimeError:
            continue
        if stats.get("nsteps", 0) >= found.get("nsteps", 0):
            found = stats
    return found


# ----------------------------------------------------------------------------------------------------------------
# Fixed-step implicit Runge-Kutta (diagonally implicit), compiled and chained with mapaccum

def fixed_step_simulator(
    model, h: float, substeps: int, n_samples: int, scheme: str = "sdirk2", newton_iterations: int = 2,
    compile_c: bool = True,
) -> tuple[ca.Function, dict[str, Any]]:
    """Function (xz0, U, p) -> (XZ, update) over `n_samples` output intervals of `substeps` steps of `h` each.

    U is (nu * (substeps + 1), n_samples): the inputs at the substep boundaries of each output interval.
    XZ is (nx + nz, n_samples), the state at the end of each interval.
    """
    compile_c = compile_c and c_compiler() is not None
    key = (id(model), h, scheme, newton_iterations, compile_c)
    if key not in _COMPILED:
        wall = time.perf_counter()
        fns = dirk_functions(model, h, scheme, newton_iterations)
        compiled = False
        if compile_c:
            fns, compiled = compile_functions(fns)
        _COMPILED[key] = (model, fns, {"compiled": compiled, "build_time_s": time.perf_counter() - wall})
    _, (factor, step), info = _COMPILED[key]
    sample_key = (*key, substeps, n_samples)
    if sample_key not in _COMPILED:
        nu = model.u.numel()
        xz_in = ca.MX.sym("xz", model.x.numel() + model.z.numel())
        U = ca.MX.sym("U", nu * (substeps + 1))
        p = ca.MX.sym("p", model.p.numel())
        xz, upd = xz_in, ca.MX(0)
        for k in range(substeps):
            u_start, u_end = U[k * nu:(k + 1) * nu], U[(k + 1) * nu:(k + 2) * nu]
            # A fresh iteration matrix every step: reusing one over a 1 ms sample made the simplified Newton
            # iteration contract badly on the stiff pressure/jet-pipe modes (10x larger errors, measured).
            xz, d = step(xz, u_start, u_end, p, *factor(xz, u_start, p))
            upd = ca.fmax(upd, d)
        sample = ca.Function("ehsa_sample", [xz_in, U, p], [xz, upd])
        _COMPILED[sample_key] = (model, sample.mapaccum("ehsa_fixed", n_samples))
    return _COMPILED[sample_key][1], info


def run_fixed_step(
    model, pvals: np.ndarray, signals: InputSignals, grid: np.ndarray, x0: np.ndarray, z0: np.ndarray,
    *, step: float = 2.5e-4, scheme: str = "sdirk2", newton_iterations: int = 2, compile_c: bool = True,
) -> Trajectory:
    """Fixed-step implicit integration on a uniform `grid`; the step is shrunk to divide the grid spacing."""
    dt = np.diff(grid)
    if not np.allclose(dt, dt[0], rtol=1e-9, atol=1e-12):
        raise BadInputError("grid", "the fixed-step method needs a uniform output grid")
    substeps = max(int(np.ceil(dt[0] / step - 1e-9)), 1)
    h = float(dt[0] / substeps)
    n = len(grid) - 1
    nu = model.u.numel()
    t_sub = grid[0] + h * np.arange((len(grid) - 1) * substeps + 1)
    u_sub = signals.sample(t_sub, model.input_names)  # (nu, K*m + 1)
    cols = [u_sub[:, k::substeps][:, : len(grid) - 1] for k in range(substeps + 1)]
    U = np.vstack(cols)  # rows: substep boundary k of each interval, stacked nu at a time
    assert U.shape == (nu * (substeps + 1), len(grid) - 1)
    xz0 = np.concatenate([x0, z0])
    wall = time.perf_counter()
    # Chained in chunks of one cached size: building mapaccum(60000) alone took ~1 s (as for Function.map).
    xz, blocks, updates = xz0, [xz0.reshape(-1, 1)], []
    for start in range(0, n, CHUNK):
        stop = min(start + CHUNK, n)
        sim, info = fixed_step_simulator(model, h, substeps, stop - start, scheme, newton_iterations, compile_c)
        XZ, upd = evaluate(sim, xz, U[:, start:stop], pvals)
        blocks.append(XZ)
        updates.append(upd.ravel())
        xz = XZ[:, -1]
    run = time.perf_counter() - wall
    XZ = np.hstack(blocks)
    upd = np.concatenate(updates)
    if not np.all(np.isfinite(XZ)):
        bad = int(np.argmax(~np.all(np.isfinite(XZ), axis=0)))
        raise ComputationError(f"fixed-step {scheme} diverged at t = {grid[bad]:.6g} s (try a smaller step)")
    nx = model.x.numel()
    stats = {**info, "scheme": scheme, "step_s": h, "newton_iterations": newton_iterations,
             "max_newton_update": float(upd.max()) if upd.size else 0.0, "integration_time_s": run}
    return Trajectory(grid, XZ[:nx], XZ[nx:], stats)


# ----------------------------------------------------------------------------------------------------------------
# scipy.integrate.solve_ivp on the same model, through CasADi Functions


class ScipyRHS:
    """Right-hand side and Jacobian of the ODE form for `solve_ivp`, evaluated through `Function.buffer()`.

    The inputs are the same spline functions of time as in the CasADi integrators, inside the Function. A plain
    `f(DM)` call costs ~80 us (DESIGN.md); the buffer interface writes into preallocated numpy arrays.
    """

    def __init__(self, model, pvals: np.ndarray, signals: InputSignals, compile_c: bool = False):
        # compile_c: the same compiled right-hand side and Jacobian as CVODES (fair speed comparisons); else the
        # model's own ODE form in CasADi's virtual machine (the most independent cross-check).
        rhs = _compiled_dae(model, "cvodes")[0] if compile_c and c_compiler() is not None else ode_rhs(model)
        t = ca.MX.sym("t")
        x, p = ca.MX.sym("x", model.x.numel()), ca.MX.sym("p", model.p.numel())
        f = rhs(x, signals.function(model.input_names)(t), p)
        self._f = ca.Function("f", [t, x, p], [f])
        self._j = ca.Function("j", [t, x, p], [ca.densify(ca.jacobian(f, x))])
        nx = model.x.numel()
        self._p = np.ascontiguousarray(pvals, dtype=float)
        self._tbuf = np.zeros(1)
        self._xbuf = np.zeros(nx)
        self._fout = np.zeros(nx)
        self._jout = np.zeros((nx, nx), order="F")
        self._fb, self._ftrigger = self._f.buffer()
        self._jb, self._jtrigger = self._j.buffer()
        for buf in (self._fb, self._jb):
            buf.set_arg(0, memoryview(self._tbuf))
            buf.set_arg(1, memoryview(self._xbuf))
            buf.set_arg(2, memoryview(self._p))
        self._fb.set_res(0, memoryview(self._fout))
        self._jb.set_res(0, memoryview(self._jout.reshape(-1, order="F")))
        self.nfev = 0
        self.njev = 0

    def fun(self, t: float, x: np.ndarray) -> np.ndarray:
        self._tbuf[0], self._xbuf[:] = t, x
        self._ftrigger()
        self.nfev += 1
        return self._fout.copy()

    def jac(self, t: float, x: np.ndarray) -> np.ndarray:
        self._tbuf[0], self._xbuf[:] = t, x
        self._jtrigger()
        self.njev += 1
        return self._jout.copy()


def run_scipy(
    model, pvals: np.ndarray, signals: InputSignals, grid: np.ndarray, x0: np.ndarray, z0: np.ndarray,
    *, method: str = "Radau", rtol: float = 1e-6, atol: float | np.ndarray = 1e-9, compile_c: bool = False,
) -> Trajectory:
    """`scipy.integrate.solve_ivp` (method Radau, BDF or LSODA) or `odeint` (LSODA through scipy's older
    interface, less Python per call) with the model's right-hand side and Jacobian through CasADi."""
    if method not in SCIPY_METHODS:
        raise BadInputError("method", f"unknown scipy method {method!r}")
    rhs = ScipyRHS(model, pvals, signals, compile_c)
    if np.ndim(atol):  # per state: the states' values (solve_ivp has no algebraic variables)
        atol = per_state_atol(model, atol)[: model.x.numel()]
    wall = time.perf_counter()
    y, extra = _scipy_integrate(rhs, grid, x0, method, rtol, atol)
    run = time.perf_counter() - wall
    solved = time.perf_counter()
    z = solve_z_on_grid(model, y, signals.sample(grid, model.input_names), pvals, z0, compile_c)
    stats = {"nfev": rhs.nfev, "njev": rhs.njev, **extra, "integration_time_s": run,
             "z_time_s": time.perf_counter() - solved,
             "rtol": rtol, "atol": float(np.min(atol)), "atol_per_state": bool(np.ndim(atol)),
             "compiled": bool(compile_c and c_compiler() is not None)}
    return Trajectory(grid, y, z, stats)


def _scipy_integrate(rhs: ScipyRHS, grid: np.ndarray, x0: np.ndarray, method: str, rtol: float, atol
                     ) -> tuple[np.ndarray, dict]:
    """(states (nx, len(grid)), solver statistics) from solve_ivp or odeint; ComputationError on failure."""
    from scipy.integrate import ODEintWarning, odeint, solve_ivp

    if method == "odeint":
        with warnings.catch_warnings():  # its failure warning says what the ComputationError below says
            warnings.simplefilter("ignore", ODEintWarning)
            y, info = odeint(rhs.fun, x0, grid, Dfun=rhs.jac, rtol=rtol, atol=atol, tfirst=True,
                             mxstep=100_000, full_output=True)
        if info["message"] != "Integration successful.":
            raise ComputationError(f"odeint failed: {info['message']}")
        return y.T, {"nsteps": int(info["nst"][-1]), "nlu": int(info["nje"][-1])}
    sol = solve_ivp(rhs.fun, (grid[0], grid[-1]), x0, method=method, t_eval=grid, rtol=rtol, atol=atol,
                    jac=rhs.jac, max_step=np.inf)
    if not sol.success:
        raise ComputationError(f"solve_ivp {method} failed: {sol.message}")
    return sol.y, {"nlu": int(sol.nlu)}
