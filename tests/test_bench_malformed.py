"""A corpus of malformed bench inputs, each through the real CLI: its exact error line, exit 2, nothing written.

Each case builds its input in a fresh folder and returns the arguments after `workbench bench convert` (the output
file is added by the test) and the error line expected on stderr.
"""

from __future__ import annotations

import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import h5py
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from bench_data import BenchRun, RunMetadata, write_run
from bench_data.channels import CHANNELS
from workbench.cli import main

N = 10  # samples of the base run, at 100 Hz
NOT_IN_VOCABULARY = "not a channel of the vocabulary; map it with a channel map (--channel-map)"
KNOWN = ".csv, .h5, .hdf, .hdf5, .mat, .mdf, .mf4, .parquet, .pq, .tdms"
Case = Callable[[Path], tuple[list[str], str]]
CASES: dict[str, Case] = {}


def case(fn: Case) -> Case:
    CASES[fn.__name__] = fn
    return fn


def channels(**changes) -> dict[str, np.ndarray]:
    """A valid run's channels (SI); a change of None removes the channel."""
    t = np.arange(N) / 100
    out = {
        "time": t, "position_command": 0.001 * np.arange(N), "rod_position": 0.001 * np.arange(N) - 0.0005,
        "p1": np.full(N, 200e5), "p2": np.full(N, 100e5),
    }
    for name, values in changes.items():
        if values is None:
            out.pop(name)
        else:
            out[name] = np.asarray(values, dtype=float)
    return out


SI_UNITS = {name: CHANNELS[name].si_unit for name in CHANNELS}


def parquet(folder: Path, meta: dict | None = None, **changes) -> Path:
    run = BenchRun(channels(**changes), RunMetadata(source_file="run.parquet", **(meta or {})))
    return write_run(run, folder / "run.parquet")


def text(folder: Path, name: str, content: str | bytes) -> Path:
    path = folder / name
    path.write_bytes(content.encode() if isinstance(content, str) else content)
    return path


GOOD_CSV = "time [s],position_command [mm],rod_position [mm]\n" + "".join(f"{k / 100},{k},{k}\n" for k in range(N))


def with_point(values, index, value):
    out = np.array(values, dtype=float)
    out[index] = value
    return out


# --- files that cannot be read ----------------------------------------------------------------------------------


@case
def empty_csv(d):
    p = text(d, "run.csv", b"")
    return [str(p)], f"{p}: empty file"


@case
def empty_parquet(d):
    p = text(d, "run.parquet", b"")
    return [str(p)], f"{p}: empty file"


@case
def missing_file(d):
    p = d / "nothere.parquet"
    return [str(p)], f"{p}: no such file"


@case
def unknown_suffix(d):
    p = text(d, "run.xyz", "1,2,3\n")
    return [str(p)], f"{p}: unknown file type '.xyz' (known: {KNOWN})"


@case
def directory_as_input(d):
    p = d / "run.csv"
    p.mkdir()
    return [str(p)], f"{p}: is a directory, not a bench file"


@case
def csv_header_only(d):
    p = text(d, "run.csv", "time [s],position_command [mm],rod_position [mm]\n")
    return [str(p)], f"{p}: no samples"


@case
def csv_not_utf8(d):
    p = text(d, "run.csv", b"time [s],p1 [\xb0C]\n0,1\n")
    return [str(p)], f"{p}: not a readable CSV file (not UTF-8 text)"


@case
def csv_text_value(d):
    p = text(d, "run.csv", GOOD_CSV.replace("0.02,2,2", "0.02,2,abc"))
    return [str(p)], f"{p}: line 4, column 3: 'abc' is not a number"


@case
def csv_empty_cell(d):
    p = text(d, "run.csv", GOOD_CSV.replace("0.01,1,1", "0.01,,1"))
    return [str(p)], f"{p}: line 3, column 2: is empty"


@case
def csv_truncated_last_row(d):
    p = text(d, "run.csv", GOOD_CSV[: GOOD_CSV.rindex(",")])
    return [str(p)], f"{p}: line {N + 1}: has 2 values, the header has 3"


@case
def truncated_parquet(d):
    p = parquet(d)
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    return [str(p)], f"{p}: not a readable Parquet file (truncated or corrupt)"


@case
def garbage_hdf5(d):
    p = text(d, "run.h5", b"\x89HDF\r\n\x1a\n" + bytes(range(256)) * 4)
    return [str(p)], f"{p}: not a readable HDF5 file (truncated or corrupt)"


@case
def truncated_hdf5(d):
    p = write_run(BenchRun(channels()), d / "run.h5")
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    return [str(p)], f"{p}: not a readable HDF5 file (truncated or corrupt)"


@case
def truncated_mat(d):
    p = write_run(BenchRun(channels()), d / "run.mat")
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    return [str(p)], f"{p}: not a readable MAT file (truncated or corrupt)"


@case
def garbage_mat(d):
    p = text(d, "run.mat", b"not a MAT file at all\n" * 20)
    return [str(p)], f"{p}: not a readable MAT file (truncated or corrupt)"


@case
def garbage_tdms(d):
    p = text(d, "run.tdms", b"TDSm" + bytes(200))
    return [str(p)], f"{p}: not a readable TDMS file (truncated or corrupt)"


@case
def truncated_tdms(d):
    p = write_run(BenchRun(channels()), d / "run.tdms")
    p.write_bytes(p.read_bytes()[:-40])
    return [str(p)], f"{p}: not a readable TDMS file (truncated: the last segment is incomplete)"


@case
def truncated_mdf(d):
    pytest.importorskip("asammdf")
    p = write_run(BenchRun(channels()), d / "run.mf4")
    p.write_bytes(p.read_bytes()[: p.stat().st_size // 2])
    return [str(p)], f"{p}: not a readable MDF file (truncated or corrupt)"


@case
def garbage_mdf(d):
    pytest.importorskip("asammdf")
    p = text(d, "run.mf4", b"\x00" * 300)
    return [str(p)], f"{p}: not a readable MDF file (no MDF identification block)"


@case
def damaged_metadata_json(d):
    table = pq.read_table(parquet(d))
    p = d / "run.parquet"
    pq.write_table(table.replace_schema_metadata({"bench_data.metadata": "{not json"}), p)
    return [str(p)], f"{p}: run metadata: is not valid JSON"


# --- channels, units and types ----------------------------------------------------------------------------------


@case
def unknown_channel(d):
    p = text(d, "run.csv", GOOD_CSV.replace("rod_position [mm]", "foo [mm]"))
    return [str(p)], f"{p}: channel foo: {NOT_IN_VOCABULARY}"


@case
def channel_without_unit(d):
    p = text(d, "run.csv", GOOD_CSV.replace("rod_position [mm]", "rod_position"))
    expected = "no unit (give it in the file, e.g. 'p1 [bar]', in a sidecar or a channel map)"
    return [str(p)], f"{p}: channel rod_position: {expected}"


@case
def unknown_unit(d):
    p = text(d, "run.csv", GOOD_CSV.replace("rod_position [mm]", "rod_position [mmm]"))
    return [str(p)], f"{p}: channel rod_position: unknown unit 'mmm'"


@case
def unit_of_the_wrong_quantity(d):
    p = text(d, "run.csv", GOOD_CSV.replace("rod_position [mm]", "rod_position [bar]"))
    return [str(p)], f"{p}: channel rod_position: unit 'bar' is a pressure; rod_position needs a length (m)"


@case
def name_and_attribute_disagree_on_the_unit(d):
    p = d / "run.h5"
    with h5py.File(p, "w") as fh:
        for name, values in channels().items():
            label = "p1 [bar]" if name == "p1" else name
            fh.create_dataset(label, data=values).attrs["unit"] = SI_UNITS[name]
    return [str(p)], f"{p}: channel p1: the name says 'bar' but the unit attribute says 'Pa'"


@case
def duplicate_channel(d):
    p = text(d, "run.csv", GOOD_CSV.replace("rod_position [mm]", "position_command [mm]"))
    return [str(p)], f"{p}: channel position_command: appears twice (position_command and position_command)"


@case
def text_column(d):
    p = d / "run.parquet"
    columns = {"time [s]": np.arange(N) / 100, "position_command [m]": np.zeros(N), "rod_position [m]": ["x"] * N}
    table = pa.table(columns)
    pq.write_table(table, p)
    return [str(p)], f"{p}: channel rod_position: values are text, expected numbers"


@case
def two_dimensional_dataset(d):
    p = d / "run.h5"
    with h5py.File(p, "w") as fh:
        for name, values in channels().items():
            fh.create_dataset(name, data=values).attrs["unit"] = SI_UNITS[name]
        fh.create_dataset("load_force", data=np.zeros((N, 3))).attrs["unit"] = "N"
    return [str(p)], f"{p}: channel load_force: expected a 1-D signal, got shape ({N}, 3)"


@case
def channel_shorter_than_time(d):
    p = d / "run.h5"
    with h5py.File(p, "w") as fh:
        fh.create_dataset("time", data=np.arange(N) / 100).attrs["unit"] = "s"
        fh.create_dataset("position_command", data=np.zeros(N)).attrs["unit"] = "mm"
        fh.create_dataset("rod_position", data=np.zeros(N - 1)).attrs["unit"] = "mm"
    return [str(p)], f"{p}: channel rod_position: has {N - 1} samples, time has {N}"


@case
def group_without_time(d):
    p = write_run(BenchRun(channels()), d / "run.h5")
    with h5py.File(p, "a") as fh:
        fh.create_group("slow").create_dataset("oil_temperature", data=np.full(3, 40.0)).attrs["unit"] = "degC"
    return [str(p)], f"{p}: group slow has no time channel"


@case
def two_time_bases_without_resample(d):
    p = d / "run.h5"
    with h5py.File(p, "w") as fh:
        fast, slow = fh.create_group("fast"), fh.create_group("slow")
        for name, values in channels().items():
            fast.create_dataset(name, data=values).attrs["unit"] = SI_UNITS[name]
        slow.create_dataset("time", data=np.arange(2) / 10).attrs["unit"] = "s"
        slow.create_dataset("oil_temperature", data=[40.0, 40.1]).attrs["unit"] = "degC"
    expected = "channels are on 2 time bases (fast at 100 Hz, slow at 10 Hz); resample them (a rate in Hz)"
    return [str(p)], f"{p}: {expected}"


# --- time base and values ---------------------------------------------------------------------------------------


@case
def missing_required_channel(d):
    p = parquet(d, rod_position=None)
    return [str(p)], f"{p}: missing required channel rod_position"


@case
def time_goes_backwards(d):
    p = parquet(d, time=with_point(np.arange(N) / 100, 3, 0.01))
    return [str(p)], f"{p}: channel time: goes backwards at sample 3 (0.02 s -> 0.01 s)"


@case
def duplicate_time_stamp(d):
    p = parquet(d, time=with_point(np.arange(N) / 100, 4, 0.03))
    return [str(p)], f"{p}: channel time: duplicate time stamp 0.03 s at sample 4"


@case
def gap_in_time(d):
    t = np.arange(N) / 100
    t[5:] += 0.03  # three samples lost after t = 0.04 s
    p = parquet(d, time=t)
    return [str(p)], f"{p}: channel time: gap of 0.04 s after t = 0.04 s (median step 0.01 s)"


@case
def nan_in_time(d):
    p = parquet(d, time=with_point(np.arange(N) / 100, 4, np.nan))
    return [str(p)], f"{p}: channel time: NaN at sample 4"


@case
def nan_value(d):
    p = parquet(d, p1=with_point(np.full(N, 200e5), 2, np.nan))
    return [str(p)], f"{p}: channel p1: NaN at sample 2 (t = 0.02 s)"


@case
def infinite_value(d):
    p = parquet(d, p2=with_point(np.full(N, 100e5), 7, -np.inf))
    return [str(p)], f"{p}: channel p2: infinite value at sample 7 (t = 0.07 s)"


@case
def negative_absolute_pressure(d):
    p = parquet(d, p2=with_point(np.full(N, 100e5), 1, -2e5))
    return [str(p)], f"{p}: channel p2: negative absolute pressure -2 bar at sample 1"


@case
def pressure_unit_mistake(d):
    # a 5000 psi reading logged with the unit "bar"
    rows = [f"{k / 100},{k},{k},{5000 if k == 6 else 200}" for k in range(N)]
    p = text(d, "run.csv", "time [s],position_command [mm],rod_position [mm],p1 [bar]\n" + "\n".join(rows) + "\n")
    return [str(p)], f"{p}: channel p1: 5000 bar at sample 6 is beyond 1000 bar (check the unit)"


@case
def position_beyond_the_stroke(d):
    p = parquet(d, rod_position=with_point(np.zeros(N), 3, 0.07))
    return [str(p)], f"{p}: channel rod_position: 70 mm at sample 3 is beyond the stroke (+-50 mm)"


@case
def position_beyond_a_declared_stroke(d):
    p = parquet(d, meta={"extra": {"stroke": "40 mm"}}, position_command=with_point(np.zeros(N), 8, -0.025))
    return [str(p)], f"{p}: channel position_command: -25 mm at sample 8 is beyond the stroke (+-20 mm)"


@case
def kelvin_written_as_celsius(d):
    rows = [f"{k / 100},{k},{k},313.15" for k in range(N)]
    p = text(d, "run.csv", "time [s],position_command [mm],rod_position [mm],oil_temperature [degC]\n"
             + "\n".join(rows) + "\n")
    expected = "313.15 degC at sample 0 is outside -40 degC to 150 degC (check the unit)"
    return [str(p)], f"{p}: channel oil_temperature: {expected}"


# --- metadata ---------------------------------------------------------------------------------------------------


@case
def supply_fraction_out_of_range(d):
    p = parquet(d, meta={"supply_fraction": 1.3})
    return [str(p)], f"{p}: metadata key supply_fraction: 1.3 is outside 0.5-1.1"


@case
def load_fraction_out_of_range(d):
    p = parquet(d, meta={"load_fraction": 2.0})
    return [str(p)], f"{p}: metadata key load_fraction: 2 is outside 0-1 (fraction of stall load)"


@case
def declared_rate_disagrees(d):
    p = parquet(d, meta={"sample_rate": 500.0})
    return [str(p)], f"{p}: metadata key sample_rate: declares 500 Hz but the time stamps give 100 Hz"


@case
def metadata_of_the_wrong_type(d):
    p = text(d, "run.csv", "# supply_fraction = 'high'\n" + GOOD_CSV)
    return [str(p)], f"{p}: metadata key supply_fraction: 'high' is not a number with a unit"


@case
def metadata_of_the_wrong_quantity(d):
    p = text(d, "run.csv", "# nominal_supply_pressure = '3 mm'\n" + GOOD_CSV)
    return [str(p)], f"{p}: metadata key nominal_supply_pressure: '3 mm' is a length, expected a pressure (Pa)"


@case
def metadata_date_not_iso(d):
    p = text(d, "run.csv", "# date = 'yesterday'\n" + GOOD_CSV)
    return [str(p)], f"{p}: metadata key date: 'yesterday' is not an ISO 8601 date"


@case
def stroke_not_a_length(d):
    p = parquet(d, meta={"extra": {"stroke": "long"}})
    return [str(p)], f"{p}: metadata key extra.stroke: 'long' is not a number with a unit"


# --- channel maps and sidecars ----------------------------------------------------------------------------------


def rig_csv(d: Path) -> Path:
    rows = [f"{k / 100},{k},{k},{200 + k}" for k in range(N)]
    return text(d, "rig.csv", "Zeit,SOLL,IST,P_A [bar]\n" + "\n".join(rows) + "\n")


RIG_MAP = '[channels]\nZeit = { name = "time", unit = "s" }\nSOLL = { name = "position_command", unit = "mm" }\n' \
    'IST = { name = "rod_position", unit = "mm" }\n'


@case
def map_to_an_unknown_channel(d):
    m = text(d, "map.toml", RIG_MAP + 'P_A = "p3"\n')
    expected = "[channels] P_A: 'p3' is not a channel of the vocabulary"
    return [str(rig_csv(d)), "--channel-map", str(m)], f"{m}: {expected}"


@case
def map_not_toml(d):
    m = text(d, "map.toml", "[channels]\nZeit = \n")
    return [str(rig_csv(d)), "--channel-map", str(m)], f"{m}: not valid TOML (line 2)"


@case
def map_names_a_missing_channel(d):
    m = text(d, "map.toml", RIG_MAP + 'P_A = "p1"\nP_B = { name = "p2", unit = "bar" }\n')
    p = rig_csv(d)
    return [str(p), "--channel-map", str(m)], f"{m}: [channels] P_B: no such channel in {p}"


@case
def map_unit_disagrees_with_the_file(d):
    m = text(d, "map.toml", RIG_MAP + 'P_A = { name = "p1", unit = "psi" }\n')
    p = rig_csv(d)
    expected = "channel P_A: the channel map says 'psi' but the file says 'bar'"
    return [str(p), "--channel-map", str(m)], f"{p}: {expected}"


@case
def map_two_sources_to_one_channel(d):
    m = text(d, "map.toml", RIG_MAP + 'P_A = "p1"\nP_B = "p1"\n')
    return [str(rig_csv(d)), "--channel-map", str(m)], f"{m}: [channels] P_B: maps to p1, already mapped from P_A"


@case
def map_unknown_section(d):
    m = text(d, "map.toml", RIG_MAP.replace("[channels]", "[chanels]"))
    expected = "[chanels]: unknown section (known: channels, metadata, options)"
    return [str(rig_csv(d)), "--channel-map", str(m)], f"{m}: {expected}"


@case
def rig_names_without_a_map(d):
    p = rig_csv(d)
    return [str(p)], f"{p}: channel Zeit: {NOT_IN_VOCABULARY}"


@case
def sidecar_with_an_unknown_unit(d):
    p = text(d, "run.csv", GOOD_CSV.replace(" [mm]", "").replace(" [s]", ""))
    text(d, "run.toml", '[channels]\ntime = { unit = "s" }\nposition_command = { unit = "mm" }\n'
         'rod_position = { unit = "milimetre" }\n')
    return [str(p)], f"{p}: channel rod_position: unknown unit 'milimetre'"


# --- options and the output -------------------------------------------------------------------------------------


@case
def negative_resample_rate(d):
    p = parquet(d)
    return [str(p), "--resample", "-5"], "--resample: must be a positive rate in Hz, got -5"


@case
def unknown_units_option(d):
    p = parquet(d)
    return [str(p), "--units", "imperial"], "--units: must be si or eng, got 'imperial'"


OUTPUT_CASES = {"output_of_unknown_type": ".xyz", "output_under_a_file": "run.parquet/out.parquet"}


def _run(capsys, argv: list[str]) -> tuple[int, str, str]:
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.parametrize("name", sorted(CASES))
def test_convert_rejects_with_one_line_and_writes_nothing(name, tmp_path, capsys):
    args, expected = CASES[name](tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    target = tmp_path / "out.parquet"
    rc, _, err = _run(capsys, ["bench", "convert", *args[:1], str(target), *args[1:]])
    assert (rc, err) == (2, f"error: {expected}\n")
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # no output, no temporary file


# inspect takes a folder as the bench files in it, and has no --units
CONVERT_ONLY = {"directory_as_input", "negative_resample_rate", "unknown_units_option"}


@pytest.mark.parametrize("name", sorted(set(CASES) - CONVERT_ONLY))
def test_inspect_reports_the_same_line(name, tmp_path, capsys):
    args, expected = CASES[name](tmp_path)
    rc, _, err = _run(capsys, ["bench", "inspect", *args])
    assert rc == 2
    assert err == f"error: {expected}\n"


@pytest.mark.parametrize("name", sorted(OUTPUT_CASES))
def test_convert_checks_the_output_before_writing(name, tmp_path, capsys):
    source = parquet(tmp_path)
    target = tmp_path / (f"out{OUTPUT_CASES[name]}" if OUTPUT_CASES[name].startswith(".") else OUTPUT_CASES[name])
    rc, _, err = _run(capsys, ["bench", "convert", str(source), str(target)])
    if name == "output_of_unknown_type":
        assert err == f"error: {target}: unknown file type '.xyz' (known: {KNOWN})\n"
    else:
        assert err == f"error: {target}: '{target.parent}' is a file, not a folder to write into\n"
    assert rc == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.parquet"]


def test_convert_creates_a_missing_output_folder(tmp_path, capsys):
    """As --out of every command: missing parent folders of the written file are created."""
    source = parquet(tmp_path)
    target = tmp_path / "missing" / "deeper" / "out.csv"
    rc, _, err = _run(capsys, ["bench", "convert", str(source), str(target)])
    assert (rc, err) == (0, f"wrote {target} (5 channels, 10 samples)\n")
    from bench_data.io import read_run

    assert read_run(target).names == read_run(source).names


def test_the_corpus_is_large_enough():
    assert len(CASES) + len(OUTPUT_CASES) >= 30


def _subprocess(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "workbench", *args], capture_output=True, text=True, timeout=60)


@pytest.mark.parametrize("name", ["truncated_parquet", "nan_value", "map_not_toml"])
def test_a_real_process_exits_2_without_a_traceback(name, tmp_path):
    args, expected = CASES[name](tmp_path)
    out = _subprocess("bench", "convert", args[0], str(tmp_path / "out.csv"), *args[1:])
    assert (out.returncode, out.stderr) == (2, f"error: {expected}\n")
    assert not (tmp_path / "out.csv").exists()


def test_mdf_without_asammdf_says_how_to_install_it(tmp_path):
    p = text(tmp_path, "run.mf4", b"MDF     4.10    ")
    code = (
        "import sys; sys.modules['asammdf'] = None\n"  # as if the optional extra were not installed
        "from workbench.cli import main\n"
        f"sys.exit(main(['bench', 'convert', {str(p)!r}, {str(tmp_path / 'out.csv')!r}]))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    expected = "reading MDF4 needs asammdf, the optional 'mdf' extra: pip install 'ehsa-workbench[mdf]'"
    assert (out.returncode, out.stderr) == (2, f"error: {p}: {expected}\n")
