"""Uncertainty of the linear-analysis results (`workbench.linear.uncertainty`) against closed forms.

On the textbook valve-cylinder model of test_linear_textbook (Merritt 1967) at null, Kc = Cd w U / sqrt(rho dp)
and Kp = 2 dp / U, and omega_h = sqrt(beta (A1^2/V1 + A2^2/V2) / m) for its rigid links: the first-order
uncertainty of each follows by hand from the parameters' standard deviations and correlation, which is what
`propagate` must reproduce. A real EHSA `linearize` folder built with `--covariance-from` records the U95 the
LIN requirements read.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from test_linear_textbook import MODEL, PARAMS, PR, PS, op

from bench_data.errors import BadInputError
from bench_data.results import ResultFolder
from workbench.linear import uncertainty
from workbench.linear.uncertainty import K95, ParameterCovariance, covariance_from_fit, propagate


@pytest.fixture(scope="module")
def propagated():
    sd = {"U": 0.25e-6, "Cd": 0.03, "beta": 0.05e9}
    corr = np.array([[1.0, 0.8, 0.0], [0.8, 1.0, -0.3], [0.0, -0.3, 1.0]])
    cov = ParameterCovariance(tuple(sd), np.array(list(sd.values())), corr)
    return sd, corr, propagate(MODEL, PARAMS, op(), cov)


def test_kp_and_kc_uncertainty_match_merritts_closed_forms(propagated):
    sd, corr, result = propagated
    v = PARAMS.values
    q = result["quantities"]
    # Kp = 2 dp / U: relative sigma is that of U alone (Cd cancels)
    assert q["Kp"]["std"] == pytest.approx(q["Kp"]["value"] * sd["U"] / v["U"], rel=0.03)
    # Kc = Cd w U / sqrt(rho dp): relative variance (sU/U)^2 + (sCd/Cd)^2 + 2 rho (sU/U)(sCd/Cd)
    ru, rc = sd["U"] / v["U"], sd["Cd"] / v["Cd"]
    expected = q["Kc"]["value"] * math.sqrt(ru**2 + rc**2 + 2 * corr[0, 1] * ru * rc)
    assert q["Kc"]["std"] == pytest.approx(expected, rel=0.03)
    # the correlation matters: without it the figure would be a quarter lower
    assert expected / (q["Kc"]["value"] * math.hypot(ru, rc)) > 1.3
    assert q["Kc"]["u95"] == pytest.approx(K95 * q["Kc"]["std"])
    assert result["sensitivities"]["Kp"]["U"] == pytest.approx(-2 * (PS - PR) / v["U"] ** 2, rel=0.03)


def test_omega_h_uncertainty_follows_the_bulk_modulus(propagated):
    sd, _, result = propagated
    q = result["quantities"]["omega_h"]
    # omega_h ~ sqrt(beta): relative sigma half that of beta (U and Cd do not move the oil spring)
    assert q["std"] == pytest.approx(q["value"] * 0.5 * sd["beta"] / PARAMS.values["beta"], rel=0.05)


def test_a_record_gets_the_u95_fields_the_requirements_read(propagated):
    _, _, result = propagated
    record = {"margins": {"phase_deg": 60.0}}
    uncertainty.attach(record, result)
    assert record["u95"]["Kp"] == result["quantities"]["Kp"]["u95"]
    assert record["margins"]["phase_deg_u95"] == result["quantities"]["phase_margin_deg"]["u95"]


def _fit_folder(path, names, std, corr):
    with ResultFolder(path, command="fit", kind="fit") as rf:
        rf.write_summary({"parameters": [{"name": n, "std": s} for n, s in zip(names, std, strict=True)],
                          "correlation": "correlation.parquet"})
        rf.write_table("correlation", {"parameter": list(names), **{n: corr[:, j] for j, n in enumerate(names)}})
    return path


def test_the_covariance_is_read_from_a_fit_folder(tmp_path):
    corr = np.array([[1.0, -0.5], [-0.5, 1.0]])
    fit = _fit_folder(tmp_path / "fit", ("a", "b"), (2.0, 3.0), corr)
    cov = covariance_from_fit(fit)
    assert cov.names == ("a", "b")
    np.testing.assert_allclose(cov.covariance, [[4.0, -3.0], [-3.0, 9.0]])
    assert covariance_from_fit(fit, names=("b",)).names == ("b",)
    with pytest.raises(BadInputError) as err:
        covariance_from_fit(fit, names=("c",))
    assert str(err.value) == f"{fit / 'summary.json'}: no estimated parameter with a finite posterior 'std' to " \
                             "propagate"
    with pytest.raises(BadInputError) as err:
        propagate(MODEL, PARAMS, op(), ParameterCovariance(("nope",), np.ones(1), np.eye(1)))
    assert str(err.value) == "cov: parameter(s) ['nope'] are not parameters of the model"


def test_a_real_linearize_folder_records_the_uncertainty(tmp_path):
    import os
    import subprocess
    import sys

    names = ("bulk_modulus_ref",)  # one parameter: three analyses (the central difference and the point)
    fit = _fit_folder(tmp_path / "fit", names, (0.05e9,), np.eye(1))
    env = {**os.environ, "COLUMNS": "200"}
    done = subprocess.run([sys.executable, "-m", "workbench", "-q", "linearize", "--out", str(tmp_path / "lin"),
                           "--covariance-from", str(fit)], capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    s = json.loads((tmp_path / "lin" / "summary.json").read_text())
    assert s["uncertainty"]["parameters"] == list(names)
    u = s["uncertainty"]["quantities"]
    assert s["margins"]["phase_deg_u95"] == u["phase_margin_deg"]["u95"] > 0
    assert s["u95"]["omega_h"] == u["omega_h"]["u95"] > 0
    # omega_h and zeta_h are one pole pair: it is among the closed-loop poles... of spool -> rod velocity, and
    # the rigid-link formula is kept apart
    assert s["omega_h"] == s["omega_mode"] and "omega_h_rigid" in s
    manifest = json.loads((tmp_path / "lin" / "manifest.json").read_text())
    assert str(fit / "summary.json") in manifest["inputs"]
