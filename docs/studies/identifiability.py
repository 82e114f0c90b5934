"""Which unit parameters can the bench runs determine? The study behind `DEFAULT_ESTIMATED`.

    python docs/studies/identifiability.py [CAMPAIGN_DIR]      (about 2 min; default: bench_data/reference)

A developer's study, not part of the estimator: it evaluates the closed-loop fit problem of `workbench fit` (all
healthy runs but two held out, 2.5 s staggered windows, outputs at 100 Hz through the anti-alias filter, shared
sensor nuisances) at the campaign's true unit (`truth.json`), with the sensitivities to all toleranced parameters
the bench model uses. For a candidate set it then runs the estimator's own uncertainty analysis
(`identification.uncertainty.analyse`: Newey-West covariance plus the consider term of the parameters left at
their nominal value), and a forward selection adds, one at a time, the parameter that most increases the number
of identifiable parameters, then most reduces the product of the spreads. Prints the spreads of the old and the
chosen default set and of the greedy sequence.
"""

from __future__ import annotations

import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np

from identification.calibrator import Calibrator, WindowSpec
from identification.data import read_runs
from identification.params import table_arrays
from identification.problem import MultiExperimentProblem, parameter_space
from identification.simulator import reduce_dae
from identification.stages import default_stages, experiments
from identification.uncertainty import analyse
from workbench.model.parameters import DEFAULT_ESTIMATED

HELD = ("s090_l60_q0p00", "s095_l30_q0p00")
PREVIOUS = ("feedback_spring_stiffness", "magnet_flux", "jet_pipe_anchor_stiffness", "jet_pressure_recovery",
            "spool_underlap", "spool_radial_clearance", "valve_discharge_coefficient", "bulk_modulus_ref",
            "air_fraction", "seal_coulomb_friction", "seal_friction_pressure_coeff", "actuator_viscous_friction",
            "h_leak")


def sensitivities(folder: Path):
    runs = read_runs([str(p) for p in sorted(folder.glob("run_*.parquet"))])
    fit = [r for r in runs if r.name not in HELD and not float(r.metadata.get("leakage_setting") or 0.0)]
    ctx, model, table = Calibrator(window=WindowSpec(rate_hz=100.0)).stage_context(fit)
    arr = table_arrays(table)
    truth = json.loads((folder / "truth.json").read_text())
    theta = np.array([truth[n] for n in arr.names])
    ctx = replace(ctx, base_params=theta)  # the stage at the unit's true parameters
    stage = default_stages(model, (2.5,))[-1]
    dae = reduce_dae(model, stage.forced, stage.outputs)
    used = set(dae.used_parameters())
    names = [n for i, n in enumerate(arr.names) if i in used and arr.sigma[i] > 0]
    space = parameter_space(table, names, 4.0)
    exps = experiments(dae, fit, ctx, 2.5)
    w = None
    scales = None
    for _ in range(2):  # residual scales from the truth's own residuals, then the Jacobian with them
        prob = MultiExperimentProblem(dae, exps, space, theta, method="fixed", nuisance="shared", compile=True,
                                      scales=scales, x_scale=ctx.x_scale(dae))
        w = prob.initial_guess(space.to_delta(theta[list(space.index)]))
        r, J = prob.residuals(w, scales is not None)
        scales = prob.channel_rms(r[: prob.n_data])
    return names, space, theta[list(space.index)], prob, r, J


class _Space:
    def __init__(self, names, sigma, value):
        self.names, self.sigma, self._value = tuple(names), sigma, value

    def to_si(self, delta):
        return self._value + self.sigma * delta


def evaluate(chosen, names, space, value, prob, r, J):
    k, nd = prob.n_params, prob.n_data
    idx = [names.index(n) for n in chosen]
    rest = [i for i in range(k) if i not in idx]
    Js = np.hstack([J[:nd, idx], J[:nd, k:]])
    return analyse(Js, r[:nd], prob.segments, _Space(chosen, space.sigma[idx], value[idx]), np.zeros(Js.shape[1]),
                   consider=J[:nd, rest])


def show(title, chosen, *args):
    u = evaluate(chosen, *args)
    determined = [d == "determined" for d in u.determination]
    print(f"\n{title}: {sum(determined)} of {len(chosen)} determined")
    for n, sd, s, e, d in zip(u.names, u.std_tolerances, u.std, u.estimate, u.determination, strict=True):
        print(f"  {n:32s} std {sd:8.3f} tolerances, 95 % half-width {196 * s / abs(e):8.2f} % {d}")


def main(folder: Path) -> None:
    names, space, value, prob, r, J = sensitivities(folder)
    args = (names, space, value, prob, r, J)
    show("previous default set", PREVIOUS, *args)
    show("DEFAULT_ESTIMATED", DEFAULT_ESTIMATED, *args)
    seen = [n for i, n in enumerate(names) if np.linalg.norm(J[: prob.n_data, i]) > 0.0]
    chosen: list[str] = []
    print("\nforward selection (determined count after each addition):")
    for _ in range(14):
        def score(n):
            u = evaluate(chosen + [n], *args)
            count = sum(d == "determined" for d in u.determination)
            return count, -float(np.sum(np.log(np.minimum(u.std_tolerances, 1e6))))
        best = max((n for n in seen if n not in chosen), key=score)
        chosen.append(best)
        print(f"  + {best:32s} {score(best)[0]}")


if __name__ == "__main__":
    default = Path(__file__).resolve().parents[2] / "bench_data" / "reference"
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else default)
