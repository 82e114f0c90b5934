"""`workbench phm prognose` on a synthetic phm-fleet + phm-diagnosis pair with a known end of life."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from workbench.cli import main

sys.path.insert(0, str(Path(__file__).resolve().parent))
from phm_prognosis_synthetic import write_pair  # noqa: E402

FAST = ["--particles", "2000", "--trajectories", "500"]


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    root = tmp_path_factory.mktemp("prog")
    fleet, diag, truth = write_pair(root, np.random.default_rng(0), actuators=3)
    out = root / "prognosis"
    assert main(["-q", "phm", "prognose", str(diag), "--out", str(out), *FAST, "--json"]) == 0
    return {"root": root, "fleet": fleet, "diag": diag, "out": out, "truth": truth}


def test_folder_and_summary_keys(run):
    out = run["out"]
    s = json.loads((out / "summary.json").read_text())
    assert s["kind"] == "phm-prognosis"
    for key in ("mean_RA", "mean_CRA", "mean_PH_FH", "alpha", "beta", "lam", "actuators"):
        assert key in s, key
    assert (s["alpha"], s["beta"], s["lam"]) == (0.2, 0.5, 0.5)
    assert [a["actuator"] for a in s["actuators"]] == [0, 1, 2]
    for a, t_eol in zip(s["actuators"], run["truth"]["t_eol"], strict=True):
        assert a["prognosed"] and a["predicted_mode"] == "internal_leakage"
        assert a["t_eol_fh"] == pytest.approx(t_eol)
        for key in ("t_detect_fh", "leak_lpm_270bar_at_detection", "RA", "CRA", "PH_FH", "alpha_lambda"):
            assert a[key] is not None, key
    manifest = json.loads((out / "manifest.json").read_text())
    assert manifest["kind"] == "phm-prognosis" and manifest["command"] == "phm prognose"
    assert str(run["fleet"] / "features.parquet") in manifest["inputs"]
    for stem in ("alpha_lambda", "rul_vs_time", "risk_of_failure"):
        assert (out / f"{stem}.svg").stat().st_size > 0 and (out / f"{stem}.png").stat().st_size > 0


def test_rul_table_and_metrics_are_consistent_and_sensible(run):
    s = json.loads((run["out"] / "summary.json").read_text())
    rul = pq.read_table(run["out"] / "rul.parquet").to_pandas()
    assert {"actuator", "t_fh", "rul_mean_fh", "rul_q05_fh", "rul_q50_fh", "rul_q95_fh", "true_rul_fh"} <= set(rul)
    for a in s["actuators"]:
        rows = rul[rul["actuator"] == a["actuator"]]
        t = rows["t_fh"].to_numpy()
        np.testing.assert_allclose(rows["true_rul_fh"], a["t_eol_fh"] - t, rtol=1e-12)
        assert t[0] >= a["t_detect_fh"] - 1e-9 and t[-1] < a["t_eol_fh"]  # from detection to end of life
        assert np.all(rows["rul_q05_fh"] <= rows["rul_q50_fh"])
        assert np.all(rows["rul_q50_fh"] <= rows["rul_q95_fh"])
        # RA in the summary is the table's median RUL at the last prediction at or before t_lambda (the default
        # statistic), RA_mean its mean RUL's
        t_lam = t[0] + 0.5 * (a["t_eol_fh"] - t[0])
        i = np.flatnonzero(t <= t_lam)[-1]
        true = rows["true_rul_fh"].iloc[i]
        assert s["statistic"] == "median"
        assert a["RA"] == pytest.approx(1 - abs(true - rows["rul_q50_fh"].iloc[i]) / true, rel=1e-9)
        assert a["RA_mean"] == pytest.approx(1 - abs(true - rows["rul_mean_fh"].iloc[i]) / true, rel=1e-9)
        assert 0 <= a["PH_FH"] <= a["t_eol_fh"] - t[0] + 1e-9
    # known truth: the synthetic leakage law is within the model class, so the predictions are good ...
    assert s["mean_RA"] > 0.7
    assert s["mean_PH_FH"] > 0.5 * np.mean([a["t_eol_fh"] - a["t_detect_fh"] for a in s["actuators"]])
    # ... and calibrated: the 5-95 % band holds the true RUL at most prediction times
    covered = (rul["true_rul_fh"] >= rul["rul_q05_fh"]) & (rul["true_rul_fh"] <= rul["rul_q95_fh"])
    assert covered.mean() > 0.7
    # the filter's leakage estimate follows the truth within a few tenths of a L/min
    track = pq.read_table(run["out"] / "track.parquet").to_pandas()
    err = track["leak_mean_lpm_270bar"] - track["true_leak_lpm_270bar"]
    assert np.sqrt(np.mean(err**2)) < 0.4
    risk = pq.read_table(run["out"] / "risk.parquet").to_pandas()
    for _, g in risk.groupby(["actuator", "t_predict_fh"]):
        assert np.all(np.diff(g["p_failure"].to_numpy()) >= 0)  # a probability of failure *by* t


def test_verdicts_come_out_the_other_way(tmp_path, capsys):
    """A misclassified detection is not prognosed; a tight alpha fails alpha-lambda; the diagnosis may name its
    fleet folder as `fleet.folder` too."""
    _, diag, _ = write_pair(tmp_path, np.random.default_rng(5), actuators=1, classify="jet_pipe_blockage",
                            fleet_key="fleet.folder")
    assert main(["-q", "phm", "prognose", str(diag), "--out", str(tmp_path / "p1"), *FAST, "--json"]) == 0
    s = json.loads((tmp_path / "p1" / "summary.json").read_text())
    assert s["actuators"][0]["prognosed"] is False and s["mean_RA"] is None
    assert s["actuators"][0]["reason"] == "classified as 'jet_pipe_blockage', not 'internal_leakage'"
    _, diag2, _ = write_pair(tmp_path / "b", np.random.default_rng(5), actuators=1)
    assert main(["-q", "phm", "prognose", str(diag2), "--out", str(tmp_path / "p2"), "--particles", "1000",
                 "--trajectories", "300", "--alpha", "0.01", "--beta", "0.9", "--json"]) == 0
    s2 = json.loads((tmp_path / "p2" / "summary.json").read_text())
    assert s2["actuators"][0]["alpha_lambda"] is False and s2["alpha_lambda_pass_rate"] == 0.0
    capsys.readouterr()


def _bad(args, capsys, out: Path) -> str:
    capsys.readouterr()
    assert main(["phm", "prognose", *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert not out.exists() and not list(out.parent.glob(f".{out.name}*"))  # no temporary, no lock
    return err[0]


def test_bad_input_one_line_exit_2_nothing_written(run, tmp_path, capsys):
    diag = str(run["diag"])
    out = tmp_path / "never"
    assert _bad([str(tmp_path / "nope")], capsys, out) == f"error: {tmp_path / 'nope'}: not found or not a folder"
    assert _bad([diag, "--alpha", "1.5"], capsys, out) == "error: --alpha: expected a value in (0, 1], got 1.5"
    assert _bad([diag, "--growth", "cubic"], capsys, out) == (
        "error: --growth: expected one of constant, time, state, got 'cubic'")
    assert _bad([diag, "--feature", "f_nope"], capsys, out) == (
        f"error: {run['fleet'] / 'features.parquet'}: missing column(s) f_nope")
    assert _bad([str(run["fleet"])], capsys, out) == (
        f"error: {run['fleet'] / 'manifest.json'}: kind is 'phm-fleet', expected 'phm-diagnosis'")
    # a user's folder is never replaced, a result folder only with --overwrite
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("keep")
    capsys.readouterr()
    assert main(["phm", "prognose", diag, "--out", str(mine)]) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: {mine}: exists and is not a result folder of the workbench; refusing to touch it")
    assert (mine / "notes.txt").read_text() == "keep"
    assert main(["phm", "prognose", diag, "--out", str(run["out"])]) == 2
    assert capsys.readouterr().err.strip() == (
        f"error: {run['out']}: holds an earlier result (replaced only when overwriting is asked for)")
    # with --overwrite it is replaced
    assert main(["-q", "phm", "prognose", diag, "--out", str(run["out"]), *FAST, "--overwrite"]) == 0


def test_changed_fleet_is_refused(tmp_path, capsys):
    fleet, diag, _ = write_pair(tmp_path, np.random.default_rng(2), actuators=1)
    truth = pq.read_table(fleet / "truth.parquet")
    pq.write_table(truth.slice(1), fleet / "truth.parquet")  # the fleet changed after the diagnosis
    assert _bad([str(diag)], capsys, tmp_path / "p") == (
        f"error: {fleet / 'truth.parquet'}: changed since the diagnosis (SHA-256 differs from the diagnosis "
        "manifest's inputs)")


def test_without_a_fault_database_each_actuator_is_fitted_on_the_others(tmp_path):
    from phm.prognose import PrognoseSettings, prognose

    _, diag, _ = write_pair(tmp_path, np.random.default_rng(3), actuators=2, fault_database=False)
    result = prognose(diag, PrognoseSettings(n_particles=1000, n_trajectories=300))
    s = result["summary"]
    assert s["measurement_data"] == "wear campaign of the other actuators"
    assert s["actuators_scored"] == 2 and s["mean_RA"] > 0.5


def test_the_feature_is_read_in_the_phases_the_diagnosis_watched(tmp_path):
    """Every window of the pair is a cruise window; a copy of each as a climb window scattered 1-6x changes the
    prognosis unless the diagnosis watched the feature in cruise only, and then the result is the original's."""
    import pandas as pd
    from phm_prognosis_synthetic import _sha

    from phm.prognose import PrognoseSettings, prognose

    settings = PrognoseSettings(n_particles=1000, n_trajectories=300)
    fleet, diag, _ = write_pair(tmp_path, np.random.default_rng(4), actuators=2)
    def leak(result) -> np.ndarray:
        return pd.DataFrame(result["track"])["leak_mean_lpm_270bar"].to_numpy()

    original = leak(prognose(diag, settings))
    feats = pd.read_parquet(fleet / "features.parquet")
    scatter = 1.0 + 5.0 * np.random.default_rng(5).random(len(feats))  # a manoeuvre-dominated phase's scatter
    noisy = feats.assign(phase="climb", f_HALeak=scatter * feats["f_HALeak"], window=feats["window"] + 1000)
    pd.concat([feats, noisy]).to_parquet(fleet / "features.parquet", index=False)
    manifest = json.loads((diag / "manifest.json").read_text())
    manifest["inputs"][str(fleet / "features.parquet")] = _sha(fleet / "features.parquet")
    (diag / "manifest.json").write_text(json.dumps(manifest))
    pooled = leak(prognose(diag, settings))
    summary = json.loads((diag / "summary.json").read_text())
    (diag / "summary.json").write_text(json.dumps({**summary, "config": {"phases": {"f_HALeak": ["cruise"]}}}))
    watched = leak(prognose(diag, settings))
    assert not np.allclose(pooled, original, rtol=0.05)
    np.testing.assert_allclose(watched, original, rtol=1e-12)


def test_the_oil_temperature_term_takes_the_temperature_out_of_the_tracking(tmp_path):
    """Synthetic fleet whose leakage share of the feature scales with 1 + 0.015 (T - 40) (T ~ U(0, 80) degC per
    flight): the fitted temperature slope is the law's (0.08 x 0.015 per K per L/min), and tracking with it errs
    less than tracking the same flights without it."""
    import pandas as pd

    from phm.prognose import PrognoseSettings, prognose

    _, diag, _ = write_pair(tmp_path, np.random.default_rng(6), actuators=2, temperature_effect=0.015)
    errors, results = {}, {}
    for use in (True, False):
        results[use] = prognose(diag, PrognoseSettings(n_particles=1000, n_trajectories=300, temperature=use))
        track = pd.DataFrame(results[use]["track"])
        errors[use] = float(np.sqrt(np.mean((track["leak_mean_lpm_270bar"] - track["true_leak_lpm_270bar"]) ** 2)))
    model = results[True]["summary"]["measurement_model"]
    assert model["form"] == "y = p(x) + (T - T_ref) (d1 x + d0)" and model["reference_temperature_c"] == 40.0
    d1, d0 = model["temperature_coef_d1_d0"]
    assert d1 == pytest.approx(0.08 * 0.015, rel=0.2) and abs(d0) < 0.2 * d1 * 6
    assert "temperature_coef_d1_d0" not in results[False]["summary"]["measurement_model"]
    assert errors[True] < 0.7 * errors[False]


def test_each_unit_tracked_on_its_own_curve_when_the_fault_database_holds_it(tmp_path):
    """Units whose leakage sensitivity differs by -40 ... +40 %: with the fault database's own leakage flights
    of each unit, its own curve tracks the leakage better than the fleet's one curve."""
    import pandas as pd

    from phm.prognose import PrognoseSettings, prognose

    _, diag, _ = write_pair(tmp_path, np.random.default_rng(9), actuators=3, slope_spread=0.4)
    errors = {}
    for own in (True, False):
        result = prognose(diag, PrognoseSettings(n_particles=1000, n_trajectories=300, per_actuator=own))
        track = pd.DataFrame(result["track"])
        errors[own] = float(np.sqrt(np.mean((track["leak_mean_lpm_270bar"] - track["true_leak_lpm_270bar"]) ** 2)))
        curves = {e["measurement_curve"] for e in result["summary"]["actuators"] if e["prognosed"]}
        assert curves == ({"own"} if own else {"fleet"})
    unit = result["summary"]["measurement_model"]
    assert "per_unit" not in unit
    assert errors[True] < 0.6 * errors[False]
