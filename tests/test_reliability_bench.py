"""Bench-data plausibility, the same run given twice, and the smaller items of issue 15 (items 6 and 7).

Validation: coil currents within +-0.5 A, the median sample interval within 1 us - 10 s, delta_p within 10 bar
(median) of p1 - p2. Each rule is shown failing on a doctored copy of a real run and passing on the shipped
runs. `fit` refuses one file given twice (by path or by content); a repeated `--param` is refused; a rod
position beyond the stroke is bad input (exit 2), not a failed solve.
"""

from __future__ import annotations

import dataclasses
import shutil
from pathlib import Path

import numpy as np
import pytest

from bench_data.errors import BadInputError
from bench_data.io import read_run
from bench_data.run import BenchRun
from bench_data.validation import DELTA_P_MISMATCH, MAX_COIL_CURRENT, SAMPLE_INTERVAL_RANGE, validate_run

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "bench_data" / "reference"
SAMPLES = ROOT / "bench_data" / "samples" / "runs"


@pytest.fixture(scope="module")
def run() -> BenchRun:
    return read_run(REFERENCE / "run_04_s090_l30_q0p00.parquet")


def _with(run: BenchRun, **channels: np.ndarray) -> BenchRun:
    return dataclasses.replace(run, channels={**run.channels, **channels})


def _problems(run: BenchRun) -> list[str]:
    return [str(p) for p in validate_run(run, where="r", strict=False)]


def test_the_shipped_runs_are_plausible():
    files = sorted(REFERENCE.glob("*.parquet")) + [p for p in sorted(SAMPLES.iterdir()) if p.suffix != ".toml"]
    assert len(files) == 22
    for path in files:
        assert validate_run(read_run(path), strict=False) == [], path


def test_a_coil_current_of_a_megaampere_is_refused(run):
    current = run["coil_current_1"].copy()
    current[100] = 1e6
    assert _problems(_with(run, coil_current_1=current)) == [
        "r: channel coil_current_1: 1e+09 mA at sample 100 is beyond +-500 mA (check the unit)"]
    current[100] = 0.9 * MAX_COIL_CURRENT  # within the limit: the other way
    assert _problems(_with(run, coil_current_1=current)) == []


def test_a_delta_p_contradicting_p1_minus_p2_is_refused(run):
    flipped = -run["delta_p"]  # wrong sign: ~85 bar of load pressure disagree by ~170 bar
    (problem,) = _problems(_with(run, delta_p=flipped))
    assert problem.startswith("r: channel delta_p: disagrees with p1 - p2 by 1")
    assert problem.endswith(" bar (median), more than 10 bar (wrong sign, channel or unit?)")
    offset = run["delta_p"] + 0.9 * DELTA_P_MISMATCH  # a transducer 9 bar off: still plausible
    assert _problems(_with(run, delta_p=offset)) == []


@pytest.mark.parametrize("step, shown", [(1e-12, "1e-12"), (1e7, "1e+07")])
def test_absurd_sample_intervals_are_refused(run, step, shown):
    time = np.arange(len(run.time)) * step
    assert _problems(_with(run.replace(sample_rate=1 / step), time=time)) == [
        f"r: channel time: median sample interval {shown} s is outside 1e-06-10 s (check the time unit)"]


def test_sample_intervals_at_the_stated_limits_pass(run):
    for step in SAMPLE_INTERVAL_RANGE:
        time = np.arange(len(run.time)) * step
        assert not any("sample interval" in p for p in _problems(_with(run, time=time)))


def test_fit_refuses_the_same_run_given_twice(tmp_path):
    from identification.data import run_files

    a, b = REFERENCE / "run_01_s085_l30_q0p00.parquet", REFERENCE / "run_04_s090_l30_q0p00.parquet"
    assert run_files([a, b]) == [a, b]
    with pytest.raises(BadInputError) as err:
        run_files([a, b, a])
    assert str(err.value) == f"{a}: given twice (also as {a})"
    copy = Path(shutil.copy(a, tmp_path / "copy.parquet"))
    with pytest.raises(BadInputError) as err:
        run_files([a, copy])
    assert str(err.value) == f"{copy}: has the same content as {a} (the same run given twice)"
    with pytest.raises(BadInputError, match="given twice"):
        run_files([REFERENCE, a])  # a folder and a file in it


def test_fit_on_the_command_line_exits_2_and_writes_nothing(tmp_path, capsys, monkeypatch):
    from workbench.cli import main

    monkeypatch.chdir(tmp_path)
    a = REFERENCE / "run_01_s085_l30_q0p00.parquet"
    assert main(["fit", str(a), str(a), "--out", "fit"]) == 2
    assert capsys.readouterr().err.strip().splitlines() == [f"error: {a}: given twice (also as {a})"]
    assert list(tmp_path.iterdir()) == []


def test_a_repeated_param_is_refused_not_overridden():
    from workbench.cli.words import parameters_from_cli

    with pytest.raises(BadInputError) as err:
        parameters_from_cli(["stroke_half=35 mm", "stroke_half=40 mm"])
    assert str(err.value) == "--param stroke_half: given twice ('stroke_half=35 mm' and 'stroke_half=40 mm')"
    with pytest.raises(BadInputError, match="--fault leakage: sets h_leak, already given"):
        parameters_from_cli(["h_leak=20 um"], ["leakage=10 um"])
    assert parameters_from_cli(["stroke_half=35 mm"])["stroke_half"] == pytest.approx(0.035)


def test_a_rod_position_beyond_the_stroke_is_bad_input():
    from workbench.linear.spec import parse_at
    from workbench.linear.trim import trim
    from workbench.model.ehsa import default_model
    from workbench.model.parameters import ParameterSet

    params = ParameterSet.nominal()
    half = params["stroke_half"]
    with pytest.raises(BadInputError) as err:
        trim(default_model(), params, parse_at("x=1000 mm"))
    assert str(err.value) == f"x: rod position 1000 mm is at or beyond the stroke (+-{half * 1e3:g} mm from " \
                             "mid-stroke)"
    with pytest.raises(BadInputError, match="at or beyond the stroke"):
        trim(default_model(), params, parse_at(f"x=-{half * 1e3:g} mm"))


def test_library_warnings_are_folded_into_the_one_error_line(tmp_path):
    """A time stamp 'inf' makes numpy warn (inf - inf) before validation names the sample: one line, exit 2."""
    import os
    import subprocess
    import sys

    lines = (SAMPLES / "supply90_sine.csv").read_text().splitlines()
    first = next(i for i, line in enumerate(lines) if not line.startswith("#")) + 1
    for i in (first + 5, first + 6):
        lines[i] = ",".join(["inf", *lines[i].split(",")[1:]])
    bad = tmp_path / "inf.csv"
    bad.write_text("\n".join(lines) + "\n")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-m", "workbench", "bench", "convert", "inf.csv", "o.parquet"],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == [
        "error: inf.csv: channel time: infinite value at sample 5 (1 library warning(s) held back; -v shows them)"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["inf.csv"]
