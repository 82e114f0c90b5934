"""Differentiable simulators of a (reduced) CasADi DAE on a uniform output grid.

Two engines share one signature, `Simulator.simulate(x0, z0, p, U)` and `Simulator.jacobian(...)`:

* `"idas"` / `"cvodes"`: the SUNDIALS integrator with outputs on the grid; derivatives with respect to the
  estimated parameters are forward sensitivities created by CasADi (exact, no finite differences). This is the
  accurate engine: the final estimate and its covariance always come from it. With `compile`, plain simulations
  run on the DAE compiled to C; the sensitivities need CasADi's own derivatives and stay in its virtual machine.
* `"fixed"`: the implicit trapezoidal step of `workbench.simulation.stepper` (solved by a Newton rootfinder,
  derivatives by the implicit-function theorem) chained with `mapaccum`; a cheaper approximation for the early
  iterations of a fit. Compiled to C through `workbench.simulation.compile` (its cache) with `compile`.

Inputs are first-order-hold (piecewise linear) between samples: the integrator carries them as extra states whose
rate is the piecewise-constant control, so a stiff model never sees a step in its input (CVODES/IDAS stop on
zero-order-hold steps, see DESIGN.md).

`reduce_dae` builds the sub-model of a fitting stage: states replaced by measured channels ("forced"), and every
state the chosen outputs do not depend on pruned away.
"""

from __future__ import annotations

import hashlib
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import casadi as ca
import numpy as np

from bench_data.errors import ComputationError
from workbench.model.dae import SymbolicDAE, output_closure, replace_states, split
from workbench.simulation.compile import compile_functions


@dataclass(frozen=True)
class StageDAE(SymbolicDAE):
    """A DAE cut from the full model, with the position of each kept state in the full model's x."""

    state_index: tuple[int, ...]
    alg_index: tuple[int, ...]


#: reduced DAEs built in this process, keyed by (id(model), forced, outputs); each entry holds its model, so the
#: id cannot be reused while the entry lives. One object per structure lets `cached_simulator` reuse the
#: simulators (and their compiled code) of every stage pass, leakage run and validation of a structure.
_REDUCED: dict[tuple, tuple[object, StageDAE]] = {}


def reduce_dae(model, forced: Mapping[str, tuple[str, float]], outputs: Sequence[str]) -> StageDAE:
    """The sub-model driven by measured channels (built once per model, forced states and outputs: the same
    object is returned for the same request).

    `forced` maps a state name of `model` to (channel, gain): the state is replaced by channel / gain (it becomes
    an input and its equation is dropped); `outputs` are output names of `model`. States and algebraic variables
    the outputs do not depend on (directly or through the remaining equations) are removed. The surgery is the
    model's DAE toolbox (`workbench.model.dae`), shared with the linear analysis.
    """
    key = (id(model), tuple(sorted((k, tuple(v)) for k, v in forced.items())), tuple(outputs))
    if key not in _REDUCED:
        if len(_REDUCED) >= SIMULATOR_CACHE_SIZE:  # the oldest out (a session building many models)
            _REDUCED.pop(next(iter(_REDUCED)))
        _REDUCED[key] = (model, _reduce_dae(model, forced, outputs))
    return _REDUCED[key][1]


def _reduce_dae(model, forced: Mapping[str, tuple[str, float]], outputs: Sequence[str]) -> StageDAE:
    rep = replace_states(model, drive=forced, outputs=[model.output_names.index(n) for n in outputs])
    keep_x, need_z = output_closure(model, rep)
    xs, zs = split(model.x), split(model.z)
    keep_z = list(range(len(zs))) if need_z else []
    ode, alg = [rep.ode[i] for i in keep_x], [rep.alg[j] for j in keep_z]
    expr = ca.vertcat(*(rep.y + ode + alg))
    # inputs the kept equations read; two forced states may read one channel (dual coil lanes): one symbol
    inputs = dict(zip(model.input_names, split(model.u), strict=True))
    if set(inputs) & set(rep.inputs):
        raise ComputationError(f"forced channels {sorted(set(inputs) & set(rep.inputs))} are model inputs")
    inputs |= rep.inputs
    used = {name: sym for name, sym in inputs.items() if ca.depends_on(expr, sym)}

    def column(exprs: list[ca.SX]) -> ca.SX:
        return ca.vertcat(*exprs) if exprs else ca.SX(0, 1)

    return StageDAE(
        x=column([xs[i] for i in keep_x]), z=column([zs[j] for j in keep_z]), u=column(list(used.values())),
        p=model.p, ode=column(ode), alg=column(alg), y=column(rep.y),
        state_names=tuple(model.state_names[i] for i in keep_x),
        alg_names=tuple(model.alg_names[j] for j in keep_z),
        input_names=tuple(used), output_names=tuple(outputs),
        state_index=tuple(keep_x), alg_index=tuple(keep_z),
    )


def full_dae(model, outputs: Sequence[str]) -> StageDAE:
    """The whole model (closed loop) with a chosen subset of outputs."""
    return reduce_dae(model, {}, outputs)


@dataclass(frozen=True)
class IntegratorOptions:
    """Tolerances of the accurate engine (relative, absolute per state is scaled by `x_scale`)."""

    rtol: float = 1e-7
    atol: float = 1e-8  # on states divided by their typical magnitude
    max_num_steps: int = 100000


class Simulator:
    """Outputs of a `StageDAE` on `n` uniform samples `dt` apart, and their parameter Jacobian.

    `sens` lists the parameter indices whose derivatives `jacobian` returns (the estimated ones); all others are
    plain inputs. Functions are built once per (DAE, n, dt, sens, method) and reused for every run of that length.
    """

    def __init__(
        self,
        dae: StageDAE,
        n: int,
        dt: float,
        sens: Sequence[int],
        method: str = "idas",
        options: IntegratorOptions | None = None,
        x_scale: np.ndarray | None = None,
        substeps: int = 4,
        sens_scale: np.ndarray | None = None,
        average: int = 1,
        compile: bool = False,
    ):
        self.dae, self.n, self.dt, self.sens = dae, int(n), float(dt), tuple(sens)
        self.compile = compile
        self.average = max(1, int(average))
        self.method = method
        opts = options or IntegratorOptions()
        nx, nz, nu, np_ = dae.nx, dae.nz, dae.u.shape[0], dae.p.shape[0]
        X0, Z0 = ca.MX.sym("x0", nx), ca.MX.sym("z0", nz)
        Zg0 = Z0
        P, D = ca.MX.sym("p", np_), ca.MX.sym("d", len(self.sens))
        U = ca.MX.sym("u", nu, self.n)
        # derivatives are taken along scaled directions (one sigma each) so the sensitivities are all O(1). The
        # scale is an input of the functions (`sens_scale` is only the default of `simulate`/`jacobian`), so one
        # simulator, and one compiled step, serves every scaling of the same directions (the leakage runs' priors
        # differ per run: with the scale baked in, each run compiled its own step)
        self.scale = np.ones(len(self.sens)) if sens_scale is None else np.asarray(sens_scale, dtype=float)
        E = np.zeros((np_, len(self.sens)))
        for j, i in enumerate(self.sens):
            E[i, j] = 1.0
        S = ca.MX.sym("scale", len(self.sens))
        Peff = P + ca.mtimes(ca.DM(E), S * D)
        if nz:
            # consistent algebraic start (and its parameter sensitivity) from the guess, by Newton in the graph
            g = ca.Function("g0", [dae.z, ca.vertcat(dae.x, dae.u, dae.p)], [dae.alg])
            # fast_newton: code-generatable, so the whole simulator can be compiled to C
            rf = ca.rootfinder("z0", "fast_newton", g, {"abstol": 1e-14, "max_iter": 30, "error_on_fail": False})
            Z0 = rf(Z0, ca.vertcat(X0, U[:, 0], Peff))
        fy = ca.Function("fy", [dae.x, dae.z, dae.u, dae.p], [dae.y])

        def outputs(Xg: ca.MX, Zg: ca.MX) -> ca.MX:
            Y = fy.map(self.n)(Xg, Zg, U, ca.repmat(Peff, 1, self.n))
            if self.average > 1:
                # outputs averaged over blocks of `average` samples, as the measured outputs are
                # (data.block_mean): the inputs keep the full rate, so a fast command edge is not smeared
                # before the model sees it
                m = self.n // self.average
                A = np.zeros((self.n, m))
                for j in range(m):
                    A[j * self.average:(j + 1) * self.average, j] = 1.0 / self.average
                Y = ca.mtimes(Y, ca.sparsify(ca.DM(A)))
            return Y

        if method == "fixed":
            self._sim = ca.Function("sim", [X0, Zg0, P, U, D, S], [outputs(*self._fixed_step(
                X0, Z0, Peff, U, max(1, int(substeps)), x_scale))])
            self._jac = None
            # unit directions: the step's sensitivities are linear in them, the scale multiplies the columns
            self._sens = self._fixed_step_sensitivities(E, max(1, int(substeps)), x_scale)
        elif method in ("idas", "cvodes"):
            # the sensitivities need CasADi's derivatives of the DAE, which a compiled one does not have: the
            # plain simulation may run on compiled code, the sensitivities stay in the virtual machine
            # built on first use: with the IDA driver below, a calibration never needs them (its accurate passes
            # and validations are plain simulations), and building them cost seconds per structure
            def build() -> None:
                plain, *native = self._sundials(X0, Z0, Peff, U, opts, x_scale,
                                                (False, True) if compile else (False,))
                Y = outputs(*plain)
                Yc = outputs(*native[0]) if native else Y
                self._sim = ca.Function("sim", [X0, Zg0, P, U, D, S], [Yc])
                self._jac = ca.Function("simjac", [X0, Zg0, P, U, D, S], [Y, ca.jacobian(ca.vec(Y.T), D)])

            self._build = build
            # plain simulations of a DAE on the compiled IDA driver (`workbench.simulation.ida`): no restart of
            # the integrator at every sample, no CasADi wrapper around each residual call
            self._ida = None
            if compile and dae.nz and method == "idas":
                from workbench.simulation.ida import ida_available

                if ida_available():
                    xs = np.ones(nx) if x_scale is None else np.maximum(np.abs(np.asarray(x_scale, float)), 1e-30)
                    self._ida = (opts, np.concatenate([opts.atol * xs, np.full(nz, opts.atol)]),
                                 ca.Function("fy", [dae.x, dae.z, dae.u, dae.p], [dae.y]).map(self.n))
        else:
            raise ValueError(f"unknown simulation method {method!r}")

    def _built(self) -> None:
        """Build the SUNDIALS functions of an "idas"/"cvodes" simulator if not done yet."""
        with _BUILD_LOCK:  # runs share a simulator across threads
            if getattr(self, "_build", None) is not None:
                self._build()
                self._build = None

    def _scaled(self, x_scale):
        """States divided by their typical magnitude, so one absolute tolerance fits them all."""
        dae = self.dae
        xs = np.ones(dae.nx) if x_scale is None else np.maximum(np.abs(np.asarray(x_scale, float)), 1e-30)
        xt = ca.SX.sym("xt", dae.nx)
        ode = ca.substitute(dae.ode, dae.x, xt * ca.DM(xs)) / ca.DM(xs)
        alg = ca.substitute(dae.alg, dae.x, xt * ca.DM(xs))
        return ca.DM(xs), xt, ode, alg

    def _sundials(self, X0, Z0, P, U, opts: IntegratorOptions, x_scale,
                  compiled: Sequence[bool] = (False,)) -> list[tuple[ca.MX, ca.MX]]:
        """States and algebraic variables on the grid by CVODES/IDAS, one (X, Z) per entry of `compiled`
        (one DAE built, integrated by each variant); a True entry runs on the DAE and its Jacobian as C code
        when a compiler is present (somewhat less CPU per IDAS simulation of the reference closed loop: the
        solver's own work dominates)."""
        dae = self.dae
        nx, nu = dae.nx, dae.u.shape[0]
        xs, xt, ode, alg = self._scaled(x_scale)
        # first-order hold: the inputs are extra states driven by their piecewise-constant rate, so the model
        # never sees a step (measured faster than interpolating a table in time, which costs O(n) per call)
        uf, rate = ca.SX.sym("uf", nu), ca.SX.sym("rate", nu)
        ode = ca.substitute(ode, dae.u, uf)
        alg = ca.substitute(alg, dae.u, uf)
        spec = {"x": ca.vertcat(xt, uf), "p": dae.p, "u": rate, "ode": ca.vertcat(ode, rate)}
        # sensitivities inside the error test: without it they are integrated at the states' step sizes only
        # and came out a few % off on the toy model
        iopts = {"reltol": opts.rtol, "abstol": opts.atol, "max_num_steps": opts.max_num_steps,
                 "fsens_err_con": True}
        if dae.nz:
            spec.update(z=dae.z, alg=alg)
            iopts["calc_ic"] = False  # z0 and its sensitivities are made consistent in the graph
        plugin = "idas" if dae.nz else "cvodes"
        grid = self.dt * np.arange(1, self.n)
        rates = (U[:, 1:] - U[:, :-1]) / self.dt
        out = []
        for c in compiled:
            F = ca.integrator("F", plugin, _compiled_dae(spec) if c else spec, 0.0, list(grid), iopts)
            res = F(x0=ca.vertcat(X0 / xs, U[:, 0]), z0=Z0, p=P, u=rates)
            Xg = ca.horzcat(X0, res["xf"][:nx, :] * ca.repmat(xs, 1, self.n - 1))
            out.append((Xg, ca.horzcat(Z0, res["zf"]) if dae.nz else ca.MX(0, self.n)))
        return out

    def _fixed_step(self, X0, Z0, P, U, substeps: int, x_scale):
        dae = self.dae
        nx, nz = dae.nx, dae.nz
        xs, wb, wa, ua, ub, pp, resid = self._trapezoid(self.dt / substeps, x_scale)
        rf = _newton(wb, wa, ua, ub, pp, resid)
        wk = wa
        for s in range(substeps):
            u0 = ua + (ub - ua) * (s / substeps)
            u1 = ua + (ub - ua) * ((s + 1) / substeps)
            wk = rf(wk, ca.vertcat(wk, u0, u1, pp))
        step = ca.Function("step", [wa, ca.vertcat(ua, ub, pp)], [wk])
        if self.compile:
            step = compiled_step(step)
        chain = step.mapaccum("chain", self.n - 1)
        Uab = ca.vertcat(U[:, :-1], U[:, 1:], ca.repmat(P, 1, self.n - 1))
        W = chain(ca.vertcat(X0 / xs, Z0), Uab)
        Xg = ca.horzcat(X0, W[:nx, :] * ca.repmat(xs, 1, self.n - 1))
        Zg = ca.horzcat(Z0, W[nx:, :]) if nz else ca.MX(0, self.n)
        return Xg, Zg

    def _trapezoid(self, h: float, x_scale):
        """Residual of one implicit trapezoid step (`workbench.simulation.stepper`) from (xa, za, ua) to
        (xb, zb, ub) in scaled states (SX), and the state scale."""
        from workbench.simulation.stepper import step_residual

        dae = self.dae
        nx, nz, nu = dae.nx, dae.nz, dae.u.shape[0]
        xs, xt, ode, alg = self._scaled(x_scale)
        f_ode = ca.Function("f_ode", [xt, dae.z, dae.u, dae.p], [ode])
        f_alg = ca.Function("f_alg", [xt, dae.z, dae.u, dae.p], [alg])
        wa, wb = ca.SX.sym("wa", nx + nz), ca.SX.sym("wb", nx + nz)
        ua, ub = ca.SX.sym("ua", nu), ca.SX.sym("ub", nu)
        pp = ca.SX.sym("p", dae.p.shape[0])
        resid = step_residual(f_ode, f_alg, nx, wa, ua, wb, ub, pp, h, "trapezoid")
        return xs, wb, wa, ua, ub, pp, resid

    def _fixed_step_sensitivities(self, E: np.ndarray, substeps: int, x_scale) -> ca.Function:
        """(x0, z0 guess, p, U) -> (Y, dY): the fixed-step chain carrying its parameter sensitivities as extra
        states, `dY` holding vec(dy_k / dD) (ny x n_sens, column-major) of every sample k in its columns.

        After the Newton solve of each step, `R(wb; wa, p) = 0` gives `dwb = -R_wb^-1 (R_wa dwa + R_p E)` in the
        `len(sens)` directions of `E`: one sparse QR solve per step and a few directional derivatives. Letting
        CasADi differentiate through the rootfinder instead formed each step's Jacobian with respect to all its
        inputs, ~110 parameters included: many times the cost of the simulation on the EHSA closed loop. Exact
        for the discrete scheme, as the automatic derivative was.
        """
        dae = self.dae
        nx, nz, nu, ns = dae.nx, dae.nz, dae.u.shape[0], E.shape[1]
        nw = nx + nz
        xs, wb, wa, ua, ub, pp, resid = self._trapezoid(self.dt / substeps, x_scale)
        rf = _newton(wb, wa, ua, ub, pp, resid)
        Ed = ca.DM(E)
        lin = ca.Function("lin", [wb, wa, ua, ub, pp],
                          [ca.jacobian(resid, wb), ca.jacobian(resid, wa), ca.jtimes(resid, pp, Ed)])
        w0, S0 = ca.MX.sym("w", nw), ca.MX.sym("S", nw, ns)
        a0, a1, pm = ca.MX.sym("ua", nu), ca.MX.sym("ub", nu), ca.MX.sym("p", pp.shape[0])
        w, S = w0, S0
        for k in range(substeps):
            u0 = a0 + (a1 - a0) * (k / substeps)
            u1 = a0 + (a1 - a0) * ((k + 1) / substeps)
            w1 = rf(w, ca.vertcat(w, u0, u1, pm))
            Rb, Ra, Rp = lin(w1, w, u0, u1, pm)
            S = -ca.solve(Rb, ca.mtimes(Ra, S) + Rp, "qr")
            w = w1
        step = ca.Function("sstep", [ca.vertcat(w0, ca.vec(S0)), ca.vertcat(a0, a1, pm)],
                           [ca.vertcat(w, ca.vec(S))])
        if self.compile:
            step = compiled_step(step)
        chain = step.mapaccum("schain", self.n - 1)

        # start: x0 as given (as for the automatic derivative), z0 consistent with it and its sensitivity
        X0, Zg, P = ca.MX.sym("x0", nx), ca.MX.sym("z0", nz), ca.MX.sym("p", pp.shape[0])
        U = ca.MX.sym("u", nu, self.n)
        Sx0 = ca.MX.zeros(nx, ns)
        if nz:
            g = ca.Function("g0", [dae.z, ca.vertcat(dae.x, dae.u, dae.p)], [dae.alg])
            rz = ca.rootfinder("z0", "fast_newton", g, {"abstol": 1e-14, "max_iter": 30, "error_on_fail": False})
            Z0 = rz(Zg, ca.vertcat(X0, U[:, 0], P))
            gl = ca.Function("gl", [dae.z, dae.x, dae.u, dae.p],
                             [ca.jacobian(dae.alg, dae.z), ca.jtimes(dae.alg, dae.p, Ed)])
            gz, gp = gl(Z0, X0, U[:, 0], P)
            Sz0 = -ca.solve(gz, gp, "qr")
        else:
            Z0, Sz0 = ca.MX(0, 1), ca.MX(0, ns)
        W0 = ca.vertcat(X0 / xs, Z0)
        Sinit = ca.vertcat(Sx0, Sz0)
        Uab = ca.vertcat(U[:, :-1], U[:, 1:], ca.repmat(P, 1, self.n - 1))
        Wall = chain(ca.vertcat(W0, ca.vec(Sinit)), Uab)
        W = ca.horzcat(W0, Wall[:nw, :])
        Sall = ca.horzcat(ca.vec(Sinit), Wall[nw:, :])

        # outputs and their sensitivities, sample by sample: dy = y_x (xs * dxt) + y_z dz + y_p E
        xk, zk, uk = ca.SX.sym("x", nx), ca.SX.sym("z", nz), ca.SX.sym("u", nu)
        pk, sk = ca.SX.sym("p", pp.shape[0]), ca.SX.sym("s", nw * ns)
        Sk = ca.reshape(sk, nw, ns)
        xphys = xk * xs
        yk = ca.substitute(dae.y, ca.vertcat(dae.x, dae.z, dae.u, dae.p), ca.vertcat(xphys, zk, uk, pk))
        dy = (ca.mtimes(ca.jacobian(yk, xk), Sk[:nx, :]) + ca.mtimes(ca.jacobian(yk, zk), Sk[nx:, :])
              + ca.jtimes(yk, pk, Ed))
        fys = ca.Function("fys", [xk, zk, uk, pk, sk], [yk, ca.vec(dy)])
        Y, DY = fys.map(self.n)(W[:nx, :], W[nx:, :], U, ca.repmat(P, 1, self.n), Sall)
        return ca.Function("simsens", [X0, Zg, P, U], [Y, DY])

    def simulate(self, x0: np.ndarray, z0: np.ndarray, p: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Outputs (n // average, ny) for inputs `U` of shape (n, nu), all SI."""
        if getattr(self, "_ida", None) is not None:
            return self._simulate_ida(x0, z0, p, U)
        self._built()
        Y = self._sim(x0, z0, p, np.asarray(U).T, np.zeros(len(self.sens)), self.scale)
        return np.asarray(Y).T

    def _simulate_ida(self, x0: np.ndarray, z0: np.ndarray, p: np.ndarray, U: np.ndarray) -> np.ndarray:
        """`simulate` on the compiled IDA driver: the same DAE, tolerances (relative; absolute on the scaled
        states, i.e. `atol * x_scale` on the states, `atol` on the algebraic variables), first-order hold of the
        inputs (a piecewise-linear polynomial through the samples), z0 as given (consistent)."""
        from workbench.simulation.ida import run_ida
        from workbench.simulation.inputs import PiecewiseCubic

        opts, atol, fy = self._ida
        U = np.asarray(U, dtype=float)
        t = self.dt * np.arange(self.n)
        varying = np.flatnonzero(np.ptp(U, axis=0) > 0).astype(np.int32)
        V = U[:, varying]
        coef = np.zeros((4, self.n - 1, varying.size))
        coef[2] = np.diff(V, axis=0) / self.dt
        coef[3] = V[:-1]
        inputs = _Held(PiecewiseCubic(U[0].copy(), varying, t, coef))
        traj = run_ida(self.dae, np.asarray(p, dtype=float), inputs, t, np.asarray(x0, dtype=float),
                       np.asarray(z0, dtype=float), rtol=opts.rtol, atol=atol, max_num_steps=opts.max_num_steps,
                       calc_ic=False)
        Y = np.asarray(fy(traj.x, traj.z, U.T, np.repeat(np.asarray(p, float).reshape(-1, 1), self.n, axis=1)))
        if self.average > 1:
            m = self.n // self.average
            Y = Y[:, : m * self.average].reshape(Y.shape[0], m, self.average).mean(axis=2)
        return Y.T

    def jacobian(
        self, x0: np.ndarray, z0: np.ndarray, p: np.ndarray, U: np.ndarray, scale: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Outputs (m, ny) and d vec(Y)/d p[sens] of shape (ny*m, len(sens)), channel-major rows
        (m = n // average); each column along its `scale` (default: the simulator's `sens_scale`)."""
        scale = self.scale if scale is None else np.asarray(scale, dtype=float)
        self._built()
        if self._jac is not None:
            Y, J = self._jac(x0, z0, p, np.asarray(U).T, np.zeros(len(self.sens)), scale)
            return np.asarray(Y).T, np.asarray(J)
        Y, DY = (np.asarray(v) for v in self._sens(x0, z0, p, np.asarray(U).T))
        ny, ns = Y.shape[0], len(self.sens)
        dY = DY.reshape(ns, ny, self.n) * scale[:, None, None]  # direction-major blocks of ny per sample
        m = self.n // self.average
        if self.average > 1:
            Y = Y[:, : m * self.average].reshape(ny, m, self.average).mean(axis=2)
            dY = dY[:, :, : m * self.average].reshape(ns, ny, m, self.average).mean(axis=3)
        return Y.T, dY.transpose(1, 2, 0).reshape(ny * m, ns)


@dataclass(frozen=True)
class _Held:
    """Inputs already in the IDA driver's polynomial form (what `run_ida` asks of an `InputSignals`)."""

    pieces: object

    def piecewise_cubic(self, _names):
        return self.pieces


_SIMULATORS: dict[tuple, Simulator] = {}
#: simulators kept per process (a calibration of the EHSA builds about eight)
SIMULATOR_CACHE_SIZE = 32
_BUILD_LOCK = threading.Lock()


def cached_simulator(dae: StageDAE, n: int, dt: float, sens: Sequence[int], method: str = "idas",
                     options: IntegratorOptions | None = None, x_scale: np.ndarray | None = None,
                     substeps: int = 4, average: int = 1, compile: bool = False) -> Simulator:
    """The `Simulator` of these settings, built once per process and reused (its CasADi functions, compiled
    steps and integrators): a calibration builds each structure once instead of once per solver pass, leakage
    run and validation. The scale of the sensitivity directions is given per call (`Simulator.jacobian`).
    Keyed by the DAE object (`reduce_dae` returns one per structure; the entry holds it, so its id stays its)."""
    opts = options or IntegratorOptions()
    xs = None if x_scale is None else np.asarray(x_scale, dtype=float)
    key = (id(dae), int(n), round(float(dt), 12), tuple(int(i) for i in sens), method,
           (opts.rtol, opts.atol, opts.max_num_steps), None if xs is None else xs.tobytes(), int(substeps),
           int(average), bool(compile))
    if key not in _SIMULATORS:
        if len(_SIMULATORS) >= SIMULATOR_CACHE_SIZE:  # the oldest out (a study over many record lengths)
            _SIMULATORS.pop(next(iter(_SIMULATORS)))
        _SIMULATORS[key] = Simulator(dae, n, dt, sens, method=method, options=opts, x_scale=xs,
                                     substeps=substeps, average=average, compile=compile)
    return _SIMULATORS[key]


def _compiled_dae(spec: dict) -> ca.Function | dict:
    """An integrator's DAE `spec` (SX expressions) as a compiled Function with its Jacobian, in CasADi's
    `dyn_in`/`dyn_out` form; `spec` itself without a C compiler."""
    empty = ca.SX(0, 1)
    t = ca.SX.sym("t")
    fn = ca.Function("stage_dae", [t, spec["x"], spec.get("z", empty), spec["p"], spec["u"]],
                     [spec["ode"], spec.get("alg", empty), empty, empty], ca.dyn_in(), ca.dyn_out())
    (fc, _), ok = compile_functions([fn, fn.jacobian()])
    return fc if ok else spec


def _newton(wb, wa, ua, ub, pp, resid) -> ca.Function:
    """The Newton solve of one implicit step for wb: a fixed number of iterations from the previous point, a
    fixed-cost approximation by design."""
    G = ca.Function("G", [wb, ca.vertcat(wa, ua, ub, pp)], [resid])
    return ca.rootfinder("rf", "fast_newton", G, {"abstol": 1e-10, "max_iter": 4, "error_on_fail": False})


_COMPILED_STEPS: dict[str, ca.Function] = {}


def compiled_step(step: ca.Function) -> ca.Function:
    """`step` as native code (`workbench.simulation.compile`: its library cache, its environment variables), or
    `step` itself without a C compiler (or if compilation fails). No derivative is compiled: the fixed-step engine
    carries its sensitivities as states (`Simulator`).

    Only the step is compiled, not the chain over the samples (which stays in CasADi's virtual machine), so one
    library serves every record length; the loaded Function is kept per process, keyed by the serialised step.
    """
    key = hashlib.sha256(step.serialize().encode()).hexdigest()
    if key not in _COMPILED_STEPS:
        (fn,), ok = compile_functions([step])
        if not ok:
            return step
        _COMPILED_STEPS[key] = fn
    return _COMPILED_STEPS[key]


def consistent_alg(dae: StageDAE, x0: np.ndarray, u0: np.ndarray, p: np.ndarray, guess: np.ndarray) -> np.ndarray:
    """Algebraic variables consistent with `x0` (Newton on alg = 0 from `guess`)."""
    if dae.nz == 0:
        return np.zeros(0)
    g = ca.Function("g", [dae.z, ca.vertcat(dae.x, dae.u, dae.p)], [dae.alg])
    rf = ca.rootfinder("z0", "newton", g, {"abstol": 1e-12, "error_on_fail": False})
    return np.asarray(rf(guess, np.concatenate([x0, u0, p]))).ravel()
