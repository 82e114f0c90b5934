"""Campaigns on the virtual bench with the real EHSA model: files, formats, bench physics, determinism.

The campaigns are short (5 s runs at 200 Hz, a quicker procedure and flowmeter) so the module runs in well under
a minute; the checks are the ones the reference campaign must pass too.
"""

from __future__ import annotations

import json
import tomllib

import numpy as np
import pytest

from bench_data.checksums import sha256_file
from bench_data.errors import BadInputError
from bench_data.io import read_run, write_run
from workbench.cli import main
from workbench.virtual_bench.campaign import (
    BENCH_TRUTH_FILE,
    MANIFEST_FILE,
    CampaignConfig,
    generate_campaign,
    read_manifest,
)
from workbench.virtual_bench.config import config_from_dict
from workbench.virtual_bench.procedure import steady_flow
from workbench.virtual_bench.rig import LPM
from workbench.virtual_bench.units import TRUTH_FILE, draw_unit, parameter_values, read_truth

#: A quicker bench for tests: 1 s pressurisation, 2.5 s steady slow ramp, a 0.4 s flowmeter (also given to the
#: CLI as a --config file).
QUICK_BENCH = """
[acquisition]
sample_rate = "200 Hz"
oversampling = 2
[bench.reducer]
pressurisation_time = "1 s"
[bench.flowmeter]
time_constant = "0.4 s"
[procedure]
steady_time = "2.5 s"
settle_time = "0.5 s"
return_time = "0.5 s"
hold_time = "0.25 s"
"""
CONFIG = config_from_dict(tomllib.loads(QUICK_BENCH), "QUICK_BENCH", CampaignConfig())
DURATION = 5.0
LEAK = 2.0 * LPM


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """Two pressures x two loads without leakage plus one 2 L/min run at 30 % load, on two workers."""
    out = tmp_path_factory.mktemp("vb") / "campaign"
    seen = []
    result = generate_campaign(
        draw_unit(11), out, pressures=(0.85, 1.0), loads=(0.3, 0.6), leakages=(0.0, LEAK),
        leakage_pressures=(1.0,), duration=DURATION, seed=5, workers=2, config=CONFIG,
        progress=lambda done, total, test_id: seen.append((done, total, test_id)),
    )
    return result, seen


def runs_by_id(campaign_result):
    result, _ = campaign_result
    return {r.test_id: read_run(result.folder / r.file) for r in result.runs}


def test_campaign_folder_holds_runs_manifest_and_truth(campaign):
    result, seen = campaign
    names = sorted(p.name for p in result.folder.iterdir())
    assert names == sorted([r.file for r in result.runs] + [MANIFEST_FILE, TRUTH_FILE, BENCH_TRUTH_FILE,
                                                            "manifest.json", "summary.json"])
    assert [s[0] for s in seen] == [1, 2, 3, 4, 5] and all(s[1] == 5 for s in seen)
    manifest = read_manifest(result.folder)
    assert [r["test_id"] for r in manifest["runs"]] == [
        "s085_l30_q0p00", "s085_l60_q0p00", "s100_l30_q0p00", "s100_l60_q0p00", "s100_l30_q2p00"]
    for entry in manifest["runs"]:
        assert sha256_file(result.folder / entry["file"]) == entry["sha256"]
    assert manifest["unit"]["serial_number"] == "VB-000011"
    assert read_truth(result.folder) == parameter_values(draw_unit(11).params)
    assert not list(result.folder.parent.glob(".campaign*"))  # no temporary folder left behind


def test_generated_runs_pass_inspection(campaign, capsys):
    result, _ = campaign
    assert main(["bench", "inspect", str(result.folder), "--json"]) == 0
    reports = json.loads(capsys.readouterr().out)
    assert len(reports) == 5 and all(r["valid"] for r in reports)


@pytest.mark.parametrize(("suffix", "mat_version"), [
    (".csv", "5"), (".h5", "5"), (".mat", "5"), (".mat", "7.3"), (".tdms", "5"), (".mf4", "5")])
def test_runs_read_back_through_every_format(campaign, tmp_path, suffix, mat_version):
    if suffix == ".mf4":
        pytest.importorskip("asammdf")  # the optional 'mdf' extra
    result, _ = campaign
    original = read_run(result.folder / result.runs[-1].file)
    converted = write_run(original, tmp_path / f"run{suffix}", mat_version=mat_version)
    again = read_run(converted)
    assert again.names == original.names
    for name in original.names:
        np.testing.assert_array_equal(again[name], original[name], err_msg=f"{suffix}: {name}")
    assert again.metadata == original.metadata


def steady_window(run) -> tuple[float, float]:
    return run.metadata.extra["leakage_window_start"], run.metadata.extra["leakage_window_end"]


def flowmeter_estimate(run) -> float:
    """The steady leakage extrapolated from the slow-ramp phase with the flowmeter's stated time constant."""
    tau = run.metadata.extra["flowmeter_time_constant"]
    return steady_flow(run.time, run["bypass_flow"], steady_window(run), tau)


def flowmeter_accuracy(run, flow: float) -> float:
    """The flowmeter's stated accuracy for a steady reading of `flow` (from the run's metadata)."""
    extra = run.metadata.extra
    return extra["flowmeter_accuracy_of_reading"] * abs(flow) + extra["flowmeter_accuracy_floor"]


def check_leakage_reading(run) -> None:
    """The flowmeter reads the leakage setting (0 for a closed restrictor) within its stated accuracy."""
    target = run.metadata.leakage_setting
    estimate = flowmeter_estimate(run)
    assert abs(estimate - target) <= flowmeter_accuracy(run, target), run.metadata.test_id
    if target > 0:  # the turbulent restrictor scaled to the seed's 270 bar: Q * sqrt(270 bar / dp)
        dp = run.metadata.extra["leakage_delta_p_steady"]
        assert run.metadata.extra["leakage_at_270bar"] == pytest.approx(estimate * np.sqrt(270e5 / dp), rel=1e-3)


def check_load_held(run, steady_tolerance: float = 0.01) -> float:
    """The load actuator holds its share of stall within `steady_tolerance` (of stall) in the steady slow ramp;
    returns the largest deviation (of stall) after pressurisation."""
    extra = run.metadata.extra
    window = steady_window(run)
    steady = (run.time >= window[0]) & (run.time <= window[1])
    held = np.mean(run["load_force"][steady]) / extra["stall_load"]
    assert held == pytest.approx(run.metadata.load_fraction, abs=steady_tolerance), run.metadata.test_id
    after = run.time >= extra["phase_pressurised"]
    return float(np.max(np.abs(run["load_force"][after] / extra["stall_load"] - run.metadata.load_fraction)))


def check_supply_fraction(run) -> None:
    """The supply channel after pressurisation matches the metadata's fraction within 1 % of nominal
    (reducer set by hand to +-0.5 bar (1 sigma), droop 0.2 bar per L/min, transducer gain 0.1 %)."""
    after = run.time >= run.metadata.extra["phase_pressurised"] + 0.1
    measured = np.mean(run["supply_pressure"][after]) / run.metadata.nominal_supply_pressure
    assert measured == pytest.approx(run.metadata.supply_fraction, abs=0.01), run.metadata.test_id


def test_the_flowmeter_reads_the_restrictor_flow_in_the_slow_ramp(campaign):
    result, _ = campaign
    runs = runs_by_id(campaign)
    leaky = runs["s100_l30_q2p00"]
    hidden = json.loads((result.folder / BENCH_TRUTH_FILE).read_text())["runs"]
    true_flow = next(h for h in hidden if h["test_id"] == "s100_l30_q2p00")["restrictor_flow_steady"]
    assert abs(flowmeter_estimate(leaky) - true_flow) <= flowmeter_accuracy(leaky, true_flow)
    assert leaky.metadata.leakage_setting == LEAK
    for run in runs.values():
        check_leakage_reading(run)


def test_the_load_actuator_holds_its_share_of_stall(campaign):
    for run in runs_by_id(campaign).values():
        worst = check_load_held(run)
        assert worst < 0.03, run.metadata.test_id  # during the sequence's sines (no step in these 5 s)


def test_the_supply_fraction_matches_the_supply_channel(campaign):
    for run in runs_by_id(campaign).values():
        check_supply_fraction(run)


def test_the_same_seed_gives_byte_identical_files_whatever_the_plan_and_workers(campaign, tmp_path):
    result, _ = campaign
    again = generate_campaign(draw_unit(11), tmp_path / "again", pressures=(1.0,), loads=(0.6,),
                              leakages=(0.0,), duration=DURATION, seed=5, workers=1, config=CONFIG)
    first = {r.test_id: r for r in result.runs}
    (record,) = again.runs
    assert (tmp_path / "again" / record.file).read_bytes() == (result.folder / first[record.test_id].file
                                                                ).read_bytes()
    assert (tmp_path / "again" / TRUTH_FILE).read_bytes() == (result.folder / TRUTH_FILE).read_bytes()


def test_a_failing_campaign_leaves_nothing_behind(tmp_path):
    def stop(done, total, record):
        raise RuntimeError("operator stopped the campaign")

    with pytest.raises(RuntimeError, match="operator stopped"):
        generate_campaign(draw_unit(1), tmp_path / "c", pressures=(1.0,), loads=(0.0,), leakages=(0.0,),
                          duration=4.5, workers=1, config=CONFIG, progress=stop)
    assert list(tmp_path.iterdir()) == []


def test_cli_refuses_a_folder_that_is_not_empty(tmp_path, capsys):
    (tmp_path / "old.txt").write_text("keep me")
    assert main(["bench", "generate", "--unit", "1", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip()
    assert err == f"error: {tmp_path}: exists and is not a result folder of the workbench; refusing to touch it"
    assert [p.name for p in tmp_path.iterdir()] == ["old.txt"]


def test_bad_destinations_and_durations_are_refused_before_any_run(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x.txt").write_text("keep me")
    with pytest.raises(BadInputError, match="exists and is not a result folder of the workbench"):
        generate_campaign(draw_unit(1), tmp_path / "full", config=CONFIG, overwrite=True)
    assert (tmp_path / "full" / "x.txt").read_text() == "keep me"
    with pytest.raises(BadInputError, match=r"^duration: 3 s is shorter than the procedure's lead-in"):
        generate_campaign(draw_unit(1), tmp_path / "short", duration=3.0, config=CONFIG)
    assert not (tmp_path / "short").exists()


def test_cli_generates_a_campaign_that_inspects_clean(tmp_path, capsys):
    out = tmp_path / "cli"
    (tmp_path / "quick.toml").write_text(QUICK_BENCH, encoding="utf-8")
    rc = main(["bench", "generate", "--unit", "3", "--out", str(out), "--pressures", "95", "--loads", "30",
               "--leakages", "0 L/min", "--duration", "5s", "--rate", "100", "--workers", "1",
               "--config", str(tmp_path / "quick.toml"), "--json"])
    assert rc == 0
    result = json.loads(capsys.readouterr().out)
    assert result["runs"] == 1 and result["unit"]["serial_number"] == "VB-000003"
    (run_file,) = result["files"]
    run = read_run(out / run_file)
    assert run.sample_rate == 100.0 and run.metadata.supply_fraction == 0.95 and run.metadata.load_fraction == 0.3
    assert run.metadata.extra["flowmeter_time_constant"] == 0.4  # from the --config file
    assert read_manifest(out)["procedure"]["steady_time"] == 2.5
    assert main(["bench", "inspect", str(out)]) == 0


@pytest.mark.parametrize(("flags", "message"), [
    (["--unit", "abc"], "error: --unit: 'abc' is neither a seed (whole number) nor a .toml parameter file"),
    (["--unit", "1", "--pressures", "40"], "error: --pressures: 40 % is outside 50-110 %"),
    (["--unit", "1", "--leakages", "1,x L/min"], "error: --leakages: 'x L/min' is not a number with a unit"),
    (["--unit", "1", "--duration", "2 s"], "error: --duration: 2 s is shorter than the procedure's lead-in"),
    (["--unit", "1", "--config", "nope.toml"], "error: nope.toml: no such configuration file"),
    (["--unit", "1", "--rate", "0"], "error: --rate: must be a positive rate in Hz, got 0"),
    (["--unit", "1", "--workers", "0"], "error: --workers: must be a whole number >= 1, got 0"),
])
def test_cli_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, flags, message):
    out = tmp_path / "bad"
    assert main(["bench", "generate", "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith(message) and "\n" not in err
    assert not out.exists() and list(tmp_path.iterdir()) == []
