"""Units, channel maps, resampling, validation rules, the sample files and the `bench` commands on good input."""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest

from bench_data import BenchRun, RunMetadata, load_channel_map, read_run, to_si, validate_run, write_run
from bench_data.errors import BadInputError
from bench_data.units import from_si, parse_quantity
from workbench.cli import main

SAMPLES = Path(__file__).resolve().parents[1] / "bench_data" / "samples"
PSI = 0.45359237 * 9.80665 / 0.0254**2  # Pa: 1 lbf/in^2 from the exact pound and inch (NIST SP 811)


# --- units ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("unit", "value", "si", "si_unit"),
    [
        ("bar", 345.0, 345e5, "Pa"),
        ("psi", 5000.0, 5000 * PSI, "Pa"),
        ("MPa", 34.5, 34.5e6, "Pa"),
        ("L/min", 3.03, 3.03e-3 / 60, "m^3/s"),
        ("lpm", 60.0, 1e-3, "m^3/s"),
        ("mm", 12.5, 12.5e-3, "m"),
        ("inch", 2.0, 0.0508, "m"),
        ("mA", 8.0, 8e-3, "A"),
        ("degC", 40.0, 313.15, "K"),
        ("°C", -40.0, 233.15, "K"),
        ("degF", 212.0, 373.15, "K"),
        ("kN", 250.0, 250e3, "N"),
        ("ms", 2.0, 2e-3, "s"),
        ("mV", 5.0, 5e-3, "V"),
    ],
)
def test_to_si_against_the_unit_definitions(unit, value, si, si_unit):
    values, got_unit = to_si(np.array([value, 0.0]), unit)
    assert got_unit == si_unit
    np.testing.assert_allclose(values[0], si, rtol=1e-14)
    np.testing.assert_allclose(from_si(values, unit), [value, 0.0], rtol=1e-14, atol=1e-12)


def test_unknown_unit_is_bad_input():
    with pytest.raises(BadInputError, match=r"^unit 'barr': not a known unit$"):
        to_si([1.0], "barr")


def test_quantities_with_units_in_text():
    assert parse_quantity("345 bar", "Pa", "k") == pytest.approx(345e5, rel=1e-15)
    assert parse_quantity("5000 psi", "Pa", "k") == pytest.approx(5000 * PSI, rel=1e-15)
    assert parse_quantity("90 %", "1", "k") == pytest.approx(0.9)
    assert parse_quantity("1.5e7", "Pa", "k") == 1.5e7  # a bare number is SI
    with pytest.raises(BadInputError, match=r"^k: '3 mm' is a length, expected a pressure \(Pa\)$"):
        parse_quantity("3 mm", "Pa", "k")


# --- the schema -------------------------------------------------------------------------------------------------


def small_run(**meta) -> BenchRun:
    t = np.arange(5) / 10
    return BenchRun({"time": t, "position_command": 0 * t, "rod_position": 1e-3 * t}, RunMetadata(**meta))


def test_bench_run_is_immutable_and_copies_its_input():
    values = np.arange(5) / 10
    run = BenchRun({"time": values, "position_command": values, "rod_position": values})
    values[0] = 99.0
    assert run["time"][0] == 0.0
    with pytest.raises(ValueError):
        run["time"][0] = 1.0
    with pytest.raises(KeyError, match="run has no channel 'p1'"):
        run["p1"]
    assert run.sample_rate == pytest.approx(10.0) and run.duration == pytest.approx(0.4)
    assert run.replace(supply_fraction=0.9).metadata.supply_fraction == 0.9
    assert run.select(["time", "rod_position"]).names == ["time", "rod_position"]


def test_validation_returns_every_problem_when_not_strict():
    run = small_run(supply_fraction=2.0, load_fraction=-1.0)
    problems = [str(p) for p in validate_run(run, "r", strict=False)]
    assert problems == [
        "r: metadata key supply_fraction: 2 is outside 0.5-1.1",
        "r: metadata key load_fraction: -1 is outside 0-1 (fraction of stall load)",
    ]
    with pytest.raises(BadInputError, match=r"^r: metadata key supply_fraction"):
        validate_run(run, "r")


def test_a_gap_is_a_step_beyond_one_and_a_half_median_steps():
    t = np.arange(10) * 0.01
    ok = t.copy()
    ok[6:] += 0.005 - 1e-12  # one step of 1.5 median steps (just under): jitter, not a gap
    gap = t.copy()
    gap[6:] += 0.0051
    zero = np.zeros(10)
    assert validate_run(BenchRun({"time": ok, "position_command": zero, "rod_position": zero}), strict=False) == []
    problems = validate_run(BenchRun({"time": gap, "position_command": zero, "rod_position": zero}), strict=False)
    assert [p.what.split(" after")[0] for p in problems] == ["gap of 0.0151 s"]


# --- channel maps, sidecars, resampling -------------------------------------------------------------------------


def test_rig_file_through_its_channel_map_with_a_calibrated_channel():
    rig = SAMPLES / "extra" / "rig_a.csv"
    run = read_run(rig, channel_map=SAMPLES / "extra" / "rig_a_map.toml")
    raw = np.loadtxt(rig, delimiter=",", skiprows=1)
    header = rig.read_text().splitlines()[0].split(",")
    col = {name: raw[:, i] for i, name in enumerate(header)}
    np.testing.assert_allclose(run["supply_pressure"], col["PT_SUP_V"] * 50.0 * 1e5, rtol=1e-15)  # V -> bar -> Pa
    np.testing.assert_allclose(run["rod_position"], col["LVDT_ROD"] * 1e-3, rtol=1e-15)
    np.testing.assert_allclose(run["oil_temperature"], col["T_OIL"] + 273.15, rtol=1e-15)
    assert run.metadata.nominal_supply_pressure == pytest.approx(5000 * PSI, rel=1e-15)
    assert run.metadata.test_id == "rigA-001" and run.metadata.supply_fraction == 0.95


def test_sidecar_gives_the_units_of_a_bare_csv():
    path = SAMPLES / "runs" / "step_sidecar.csv"
    raw = np.loadtxt(path, delimiter=",", skiprows=1)
    run = read_run(path)
    np.testing.assert_allclose(run["p1"], raw[:, run.names.index("p1")] * 1e5, rtol=1e-15)
    assert run.metadata.supply_fraction == 0.85
    assert load_channel_map(path.with_suffix(".toml")).entries["p1"].unit == "bar"


def two_rate_file(path: Path) -> Path:
    """Linear signals at 100 Hz and 10 Hz over 0-1 s, so linear interpolation is exact."""
    with h5py.File(path, "w") as fh:
        fast, slow = fh.create_group("fast"), fh.create_group("slow")
        t_fast, t_slow = np.arange(101) / 100, np.arange(11) / 10
        for group, t in ((fast, t_fast), (slow, t_slow)):
            group.create_dataset("time", data=t).attrs["unit"] = "s"
        fast.create_dataset("position_command", data=2.0 * t_fast).attrs["unit"] = "mm"
        fast.create_dataset("rod_position", data=1.0 * t_fast).attrs["unit"] = "mm"
        slow.create_dataset("oil_temperature", data=40.0 + 3.0 * t_slow).attrs["unit"] = "degC"
    return path


def test_resampling_onto_one_time_base_is_recorded(tmp_path):
    run = read_run(two_rate_file(tmp_path / "two.h5"), resample=40.0)
    np.testing.assert_allclose(run.time, np.arange(41) / 40, rtol=0, atol=1e-15)
    np.testing.assert_allclose(run["position_command"], 2e-3 * run.time, rtol=1e-12, atol=1e-18)
    np.testing.assert_allclose(run["oil_temperature"], 313.15 + 3.0 * run.time, rtol=1e-14)
    assert run.metadata.resampled and run.metadata.sample_rate == 40.0
    assert run.metadata.extra["resampled_from"] == {"fast": 100.0, "slow": 10.0}
    assert not read_run(SAMPLES / "runs" / "nominal_sine.parquet").metadata.resampled


def test_convert_resamples_and_writes_only_the_target(tmp_path, capsys):
    source = two_rate_file(tmp_path / "two.h5")
    target = tmp_path / "one.csv"
    assert main(["bench", "convert", str(source), str(target), "--resample", "20", "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert result["samples"] == 21 and result["resampled"] is True
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.csv", "two.h5"]
    assert read_run(target).metadata.resampled


# --- the sample files and the commands --------------------------------------------------------------------------


def test_the_sample_script_reproduces_the_committed_files(tmp_path):
    from bench_data.samples.make_samples import main as make

    has_mdf = True
    try:
        import asammdf  # noqa: F401
    except ImportError:
        has_mdf = False
    written = make(tmp_path)
    for path in written:
        committed = SAMPLES / path.relative_to(tmp_path)
        assert committed.read_bytes() == path.read_bytes(), committed.name
        assert path.stat().st_size < 120_000
    assert (tmp_path / "extra" / "nominal_sine.mf4").exists() == has_mdf


def test_inspect_the_demo_folder_passes(capsys):
    files = sorted(str(p) for p in (SAMPLES / "runs").iterdir())
    assert main(["bench", "inspect", *files, "--json"]) == 0
    reports = json.loads(capsys.readouterr().out)
    assert len(reports) == len(files) - 1  # the sidecar TOML is read with its CSV, not on its own
    assert all(r["valid"] and r["problems"] == [] for r in reports)
    formats = {r["format"] for r in reports}
    assert formats == {"parquet", "csv", "mat", "hdf5", "tdms"}
    nominal = next(r for r in reports if r["file"].endswith("nominal_sine.parquet"))
    p1 = next(c for c in nominal["channels"] if c["name"] == "p1")
    run = read_run(SAMPLES / "runs" / "nominal_sine.parquet")
    assert (p1["unit"], p1["minimum"]) == ("bar", pytest.approx(run["p1"].min() / 1e5, rel=1e-12))
    assert nominal["samples"] == len(run) and nominal["sample_rate"] == 500.0


def test_inspect_table_shows_units_and_verdict(capsys):
    assert main(["bench", "inspect", str(SAMPLES / "runs" / "leak_sine.h5")]) == 0
    out = capsys.readouterr().out
    assert "bypass_flow" in out and "L/min" in out and "verdict: valid" in out
    assert "leakage setting 3.03 L/min" in out


def test_waveform_tdms_time_comes_from_the_increment():
    run = read_run(SAMPLES / "runs" / "leak_waveform.tdms")
    np.testing.assert_allclose(run.time, np.arange(len(run)) * (1 / 500), rtol=0, atol=1e-15)
    assert run.metadata.extra["operator"] == "bench 3"


def test_convert_to_engineering_units_and_back(tmp_path, capsys):
    source = SAMPLES / "runs" / "nominal_sine.parquet"
    for suffix in (".csv", ".mat"):
        target = tmp_path / f"eng{suffix}"
        assert main(["bench", "convert", str(source), str(target), "--units", "eng"]) == 0
        back, original = read_run(target), read_run(source)
        assert back.metadata == original.metadata
        for name in original.names:
            np.testing.assert_allclose(back[name], original[name], rtol=1e-14, atol=1e-18)
    assert "p1 [bar]" in (tmp_path / "eng.csv").read_text().splitlines()[1]


def test_inspect_a_folder_and_a_multirate_file_with_resample(tmp_path, capsys):
    shutil.copy(SAMPLES / "extra" / "multirate.h5", tmp_path)
    assert main(["bench", "inspect", str(tmp_path), "--resample", "100"]) == 0
    assert "resampled yes" in capsys.readouterr().out


def test_bench_help_lists_its_commands(capsys):
    assert main(["bench", "--help"]) == 0
    out = capsys.readouterr().out
    assert "inspect" in out and "convert" in out


def test_metadata_extra_must_be_json(tmp_path):
    run = small_run(extra={"bad": math.nan})
    with pytest.raises(BadInputError, match=r"^run metadata: extra: cannot be stored as JSON"):
        write_run(run, tmp_path / "x.parquet")
    assert list(tmp_path.iterdir()) == []
