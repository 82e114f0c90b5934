"""`workbench fit`: bad inputs give one line and exit 2 before anything is computed or written; a short real fit
on the reference campaign writes the folder of reports/SCHEMAS.md (`fit`).

The real fit here is reduced so the test stays short: three reference runs + one held out, 1 s windows from the
hold at zero, outputs at 50 Hz, two parameters.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bench_data.io import read_run, write_run
from workbench.cli import main

REFERENCE = Path(__file__).resolve().parent.parent / "bench_data" / "reference"
RUNS = [REFERENCE / f"{n}.parquet" for n in ("run_01_s085_l30_q0p00", "run_04_s090_l30_q0p00",
                                              "run_11_s100_l60_q0p00", "run_07_s095_l30_q0p00")]


LEAK_RUN = REFERENCE / "run_14_s100_l30_q3p00.parquet"


def _fit(tmp_path: Path, *args: str, runs: tuple[Path, ...] = tuple(RUNS)) -> tuple[int, Path]:
    out = tmp_path / "fit"
    return main(["fit", *map(str, runs), "--out", str(out), *args]), out


def test_unknown_parameter_exits_2_and_writes_nothing(tmp_path, capsys):
    rc, out = _fit(tmp_path, "--params", "h_leak,no_such_thing")
    assert rc == 2
    assert capsys.readouterr().err.strip().endswith("--params: unknown parameter 'no_such_thing' (see the "
                                                    "parameter table)")
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_runs_of_two_units_exit_2(tmp_path, capsys):
    run = read_run(RUNS[0])
    other = tmp_path / "other.parquet"
    write_run(run.replace(serial_number="VB-000007", test_id="other_unit"), other)
    out = tmp_path / "fit"
    rc = main(["fit", *map(str, RUNS[:2]), str(other), "--out", str(out)])
    assert rc == 2
    assert "other_unit: is from unit 'VB-000007' but s085_l30_q0p00 is from unit" in capsys.readouterr().err
    assert not out.exists()


def test_a_missing_channel_exits_2(tmp_path, capsys):
    run = read_run(RUNS[0])
    cut = tmp_path / "cut.parquet"
    write_run(run.select([n for n in run.names if n != "spool_position"]), cut)
    rc = main(["fit", str(cut), str(RUNS[1]), "--out", str(tmp_path / "fit")])
    assert rc == 2
    assert capsys.readouterr().err.strip().endswith("s085_l30_q0p00: has no channel 'spool_position', which the "
                                                    "servo-valve stage needs")


def test_bad_config_key_exits_2(tmp_path, capsys):
    cfg = tmp_path / "fit.toml"
    cfg.write_text("[window]\nlengths = [1.0]\n", encoding="utf-8")
    rc, out = _fit(tmp_path, "--config", str(cfg))
    assert rc == 2
    assert "fit.toml: key window.lengths: unknown key" in capsys.readouterr().err
    assert not out.exists()


def test_a_bad_undetermined_value_exits_2_naming_the_flag(tmp_path, capsys):
    rc, out = _fit(tmp_path, "--undetermined-value", "prior")
    assert rc == 2
    assert "--undetermined-value: must be one of nominal, estimate, got 'prior'" in capsys.readouterr().err
    assert not out.exists()


@pytest.mark.slow
def test_a_short_fit_writes_the_schema_folder(tmp_path):
    cfg = tmp_path / "fit.toml"
    cfg.write_text('params = ["valve_discharge_coefficient", "h_leak"]\n'
                   'holdout = ["run_07_s095_l30_q0p00", "run_14_s100_l30_q3p00"]\n'
                   '[window]\nlengths_s = [1.0]\nrate_hz = 50.0\n', encoding="utf-8")
    rc, out = _fit(tmp_path, "--config", str(cfg), runs=(*RUNS, LEAK_RUN))
    assert rc == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["kind"] == "fit"
    from reports.folders import load_folder
    from reports.schemas import check_summary

    check_summary(load_folder(out))  # the report reads it as SCHEMAS.md says (raises on a bad key)
    assert [p["name"] for p in summary["parameters"]] == ["valve_discharge_coefficient", "h_leak"]
    from identification.report import PARAMETER_FIELDS

    for p in summary["parameters"]:
        assert set(PARAMETER_FIELDS) <= set(p) and "identifiable" not in p
        assert all(p[k] is not None for k in PARAMETER_FIELDS)  # with the prior every interval is finite
        assert p["ci95_low"] < p["estimate"] < p["ci95_high"]
        assert p["data_share"] == pytest.approx(1.0 - p["std_ratio"] ** 2)
        assert p["std"] == pytest.approx(p["std_ratio"] * p["prior_std"])
        assert p["determination"] in ("determined", "partly determined", "not determined")
        assert p["bound_low"] < p["tolerance_low"] < p["nominal"] < p["tolerance_high"] < p["bound_high"]
    assert summary["validation"][0]["run"] == "s095_l30_q0p00"
    # the held-out leakage run is truly held out: not fitted, its by-pass predicted from the flowmeter alone
    # (Cd A = Q / sqrt(2 dp / rho), so the 270 bar flow is Q sqrt(270 bar / dp) whatever the density)
    md = read_run(LEAK_RUN).metadata.extra
    (leak,) = summary["leakage"]
    assert leak["source"] == "flowmeter" and leak["held_out"] is True
    expect = abs(md["leakage_flowmeter_steady"]) * (270e5 / abs(md["leakage_delta_p_steady"])) ** 0.5
    assert leak["estimated_flow_270bar"] == pytest.approx(expect, rel=1e-9)
    # its interval is the flowmeter's stated accuracy (1 % of reading + 0.02 L/min on this bench)
    q = abs(md["leakage_flowmeter_steady"])
    rel = (md["flowmeter_accuracy_of_reading"] * q + md["flowmeter_accuracy_floor"]) / q
    assert leak["leak_coefficient_ci95_low"] == pytest.approx(leak["leak_coefficient"] * (1 - rel), rel=1e-12)
    assert leak["leak_coefficient_ci95_high"] == pytest.approx(leak["leak_coefficient"] * (1 + rel), rel=1e-12)
    assert leak["estimated_flow_270bar_u95"] is None  # the flowmeter against itself: no evidence for CAL-005
    assert [v["run"] for v in summary["validation"]] == ["s095_l30_q0p00", "s100_l30_q3p00"]
    roles = {r["id"]: r["role"] for r in summary["runs"]}
    assert roles["s100_l30_q3p00"] == "holdout"
    assert "s100_l30_q3p00" not in summary["method"]["window_offsets_s"]  # never fitted
    assert set(summary["validation"][0]["fit"]) >= {"rod_position", "delta_p"}
    for name in ("calibrated.toml", "solver.log", "correlation.parquet", "estimates.parquet",
                 "validation.parquet", "overlay_s095_l30_q0p00.svg", "manifest.json"):
        assert (out / name).is_file(), name
    from workbench.model import ParameterSet

    calibrated = ParameterSet.from_toml(out / "calibrated.toml")
    text = (out / "calibrated.toml").read_text()
    for p in summary["parameters"]:
        assert calibrated[p["name"]] == pytest.approx(p["used_value"], rel=1e-9)
        line = next(t for t in text.splitlines() if t.startswith(p["name"] + " ="))
        assert p["determination"] in line
        if p["determination"] != "not determined":
            assert p["used_value"] == p["estimate"] and "# estimate" in line
        else:
            assert p["used_value"] == p["nominal"] and "# nominal kept" in line
