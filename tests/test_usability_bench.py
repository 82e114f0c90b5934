"""Bringing your own data: `bench channels` on every shipped format and on TDMS/MDF4 files with a rig's own
channel names, the starter map that reads them, inspect's recursion, the channel map it names, the defaulted
metadata warning, and convert's overwrite rule."""

import json
from pathlib import Path

import numpy as np
import pytest

from bench_data.channel_map import load_channel_map
from bench_data.io import read_run
from bench_data.listing import guess_channel, list_channels
from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
SAMPLES = ROOT / "bench_data" / "samples"
SHIPPED = sorted(p for p in SAMPLES.rglob("*") if p.suffix in (".parquet", ".csv", ".mat", ".h5", ".tdms", ".mf4"))


def test_every_shipped_format_is_a_sample():
    assert {p.suffix for p in SHIPPED} == {".parquet", ".csv", ".mat", ".h5", ".tdms", ".mf4"}


@pytest.mark.parametrize("path", SHIPPED, ids=lambda p: p.name)
def test_channels_lists_what_the_reader_maps(path):
    listing = list_channels(path)
    run_rate = 500.0
    if path.name == "multirate.h5":  # two time bases: 1000 Hz and 10 Hz groups
        assert {c.group: c.rate for c in listing.channels} == {"fast": pytest.approx(1000.0),
                                                                  "slow": pytest.approx(10.0)}
        return
    assert all(c.rate == pytest.approx(run_rate) for c in listing.channels)
    if path.name == "rig_a.csv":  # the rig's own names: read through the shipped map
        run = read_run(path, channel_map=SAMPLES / "extra" / "rig_a_map.toml", validate=False)
    else:
        run = read_run(path, validate=False)
    assert all(c.samples == len(run) for c in listing.channels)
    assert sorted(c.guess for c in listing.channels) == sorted(run.names)
    assert (listing.sidecar is not None) == (path.name == "step_sidecar.csv")


def _foreign_tdms(path: Path, t, p_a, rod):
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    objects = [RootObject(properties={"serial_number": "SN-7", "nominal_supply_pressure": "300 bar"}),
               GroupObject("Messung"),
               ChannelObject("Messung", "Zeit", t, properties={"unit_string": "s"}),
               ChannelObject("Messung", "P_A", p_a, properties={"unit_string": "bar"}),
               ChannelObject("Messung", "LVDT_ROD", rod, properties={"unit_string": "mm"})]
    with TdmsWriter(str(path)) as writer:
        writer.write_segment(objects)


def _foreign_mdf(path: Path, t, p_a, rod):
    import asammdf

    mdf = asammdf.MDF(version="4.10")
    mdf.append([asammdf.Signal(p_a, t, name="P_A", unit="bar"), asammdf.Signal(rod, t, name="LVDT_ROD",
                                                                                 unit="mm")])
    mdf.save(str(path), overwrite=True)
    mdf.close()


@pytest.mark.parametrize("writer", [_foreign_tdms, _foreign_mdf], ids=["tdms", "mdf4"])
def test_a_foreign_file_is_listed_and_its_starter_map_reads_it_exactly(tmp_path, writer, capsys):
    t = np.arange(200) / 1000.0
    p_a = 150.0 + 10.0 * np.sin(2 * np.pi * 5 * t)
    rod = 2.0 * np.sin(2 * np.pi * 1 * t)
    path = tmp_path / ("rig.tdms" if writer is _foreign_tdms else "rig.mf4")
    writer(path, t, p_a, rod)
    map_file = tmp_path / "rig_map.toml"
    assert main(["bench", "channels", str(path), "--map-out", str(map_file), "--json"]) == 0
    listed = json.loads(capsys.readouterr().out)
    by_name = {c["name"]: c for c in listed["channels"]}
    assert by_name["P_A"]["unit"] == "bar" and by_name["P_A"]["guess"] == "p1"
    assert by_name["LVDT_ROD"]["unit"] == "mm" and by_name["LVDT_ROD"]["guess"] == "rod_position"
    assert all(c["rate"] == pytest.approx(1000.0) and c["samples"] == 200 for c in listed["channels"])
    assert map_file.read_text() == listed["starter_map"]
    run = read_run(path, channel_map=load_channel_map(map_file), validate=False)
    assert np.array_equal(run["p1"], p_a * 1e5)  # bar -> Pa: a power-of-ten factor, exact
    assert np.allclose(run["rod_position"], rod * 1e-3, rtol=1e-15, atol=0)
    # a second --map-out to the same file is refused, nothing changed
    before = map_file.read_bytes()
    assert main(["bench", "channels", str(path), "--map-out", str(map_file)]) == 2
    assert "exists (replaced only when overwriting is asked for)" in capsys.readouterr().err
    assert map_file.read_bytes() == before


def test_a_name_without_a_guess_is_a_question_mark_the_map_refuses(tmp_path):
    path = tmp_path / "odd.csv"
    path.write_text("Zeit [s],KANAL_17 [V]\n0,1\n0.001,2\n")
    listing = list_channels(path)
    assert [c.guess for c in listing.channels] == ["time", None]
    starter = tmp_path / "odd.toml.txt"
    starter.write_text(listing.starter_map())
    from bench_data.errors import BadInputError

    with pytest.raises(BadInputError, match="'\\?' is not a channel of the vocabulary"):
        load_channel_map(starter.rename(tmp_path / "odd_map.toml"))


@pytest.mark.parametrize(("name", "unit", "expected"), [
    ("p1", "bar", "p1"), ("Zeit", None, "time"), ("PT_SUP", "bar", "supply_pressure"),
    ("P_A", "bar", "p1"), ("P_A", "mm", None), ("T_OIL", "degC", "oil_temperature"), ("whatever", "s", "time"),
])
def test_guesses_follow_the_name_and_agree_with_the_unit(name, unit, expected):
    assert guess_channel(name, unit) == expected


def test_inspect_recurses_into_sample_folders_and_says_what_it_skipped(capsys):
    assert main(["bench", "inspect", str(SAMPLES), "--json"]) == 2  # rig_a.csv needs its map, multirate a rate
    captured = capsys.readouterr()
    reports = json.loads(captured.out)
    assert {Path(r["file"]).name for r in reports} == {p.name for p in SHIPPED}
    sidecar = SAMPLES / "runs" / "step_sidecar.toml"
    assert f"skipped {sidecar}: sidecar of a bench file, read with it" in captured.err
    assert f"skipped {SAMPLES / 'make_samples.py'}: not a bench file" in captured.err
    assert main(["bench", "inspect", str(SAMPLES), "--depth", "1"]) == 2
    assert capsys.readouterr().err.strip().endswith(
        f"error: {SAMPLES}: no bench files to inspect (searched 1 level(s) down; --depth searches deeper)")


def test_inspect_names_the_channel_map_it_applied(capsys):
    sidecar = SAMPLES / "runs" / "step_sidecar.csv"
    assert main(["bench", "inspect", str(sidecar)]) == 0
    assert f"channel map: {SAMPLES / 'runs' / 'step_sidecar.toml'} (sidecar)" in capsys.readouterr().out
    rig, rig_map = SAMPLES / "extra" / "rig_a.csv", SAMPLES / "extra" / "rig_a_map.toml"
    assert main(["bench", "inspect", str(rig), "--channel-map", str(rig_map), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["channel_map"] == f"{rig_map} (given)"
    assert main(["bench", "inspect", str(SAMPLES / "runs" / "nominal_sine.parquet"), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)[0]["channel_map"] == ""


def test_a_defaulted_supply_pressure_is_a_warning_in_the_output_and_the_folder(tmp_path, capsys):
    tdms = SAMPLES / "runs" / "leak_waveform.tdms"  # carries no nominal supply pressure
    out = tmp_path / "inspect"
    assert main(["bench", "inspect", str(tdms), "--out", str(out)]) == 0
    line = f"{tdms}: metadata field nominal_supply_pressure missing; assumed 345 bar"
    assert f"warning: {line}" in capsys.readouterr().err
    assert line in json.loads((out / "manifest.json").read_text())["warnings"]
    # the other way: a file that states it gets no warning
    assert main(["bench", "inspect", str(SAMPLES / "runs" / "nominal_sine.parquet"), "--json"]) == 0
    captured = capsys.readouterr()
    assert "warning" not in captured.err and json.loads(captured.out)[0]["warnings"] == []


def test_convert_says_its_map_and_warning_and_refuses_to_replace_without_overwrite(tmp_path, capsys):
    rig, rig_map = SAMPLES / "extra" / "rig_a.csv", SAMPLES / "extra" / "rig_a_map.toml"
    target = tmp_path / "rig.parquet"
    assert main(["bench", "convert", str(rig), str(target), "--channel-map", str(rig_map), "--json"]) == 0
    captured = capsys.readouterr()
    assert f"channel map: {rig_map} (given)" in captured.err
    assert json.loads(captured.out)["channel_map"] == f"{rig_map} (given)"
    before = target.read_bytes()
    tdms = SAMPLES / "runs" / "leak_waveform.tdms"
    assert main(["bench", "convert", str(tdms), str(target)]) == 2
    assert capsys.readouterr().err.strip() == \
        f"error: {target}: exists (replaced only when overwriting is asked for)"
    assert target.read_bytes() == before
    assert main(["bench", "convert", str(tdms), str(target), "--overwrite"]) == 0
    assert "metadata field nominal_supply_pressure missing; assumed 345 bar" in capsys.readouterr().err
    assert read_run(target).metadata.test_id == "T07-waveform"
    assert main(["bench", "convert", str(target), str(target), "--overwrite"]) == 2
    assert capsys.readouterr().err.strip() == f"error: {target}: is the input file; name another file to write"
