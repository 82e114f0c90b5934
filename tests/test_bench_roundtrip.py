"""Every format writes a run and reads it back exactly: random channel sets, rates, lengths, values, metadata."""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra import numpy as hnp

from bench_data import BenchRun, RunMetadata, read_run, write_run
from bench_data.channels import CHANNELS
from bench_data.run import REQUIRED_CHANNELS

# suffix and writer options of every format written (MAT in both versions)
FORMATS = [
    (".parquet", {}), (".csv", {}), (".h5", {}), (".tdms", {}), (".mat", {}), (".mat", {"mat_version": "7.3"}),
    (".mf4", {}),
]
OPTIONAL = [c for c in CHANNELS if c not in REQUIRED_CHANNELS]

finite = st.floats(allow_nan=False, allow_infinity=False, width=64)
any_float = st.floats(allow_nan=True, allow_infinity=True, width=64)
text = st.text(st.characters(codec="utf-8", exclude_categories=("Cs",)), max_size=20)
json_value = st.recursive(
    st.none() | st.booleans() | st.integers(-(2**53), 2**53) | finite | text,
    lambda inner: st.lists(inner, max_size=3) | st.dictionaries(text, inner, max_size=3), max_leaves=6,
)


@st.composite
def bench_runs(draw, elements=any_float) -> BenchRun:
    names = [*REQUIRED_CHANNELS, *draw(st.lists(st.sampled_from(OPTIONAL), unique=True, max_size=len(OPTIONAL)))]
    n = draw(st.integers(2, 60))
    rate = draw(st.floats(0.5, 50_000.0))
    start = draw(st.floats(-1e3, 1e3))
    channels = {"time": start + np.arange(n) / rate}
    for name in names[1:]:
        channels[name] = draw(hnp.arrays(np.float64, n, elements=elements))
    metadata = RunMetadata(
        part_number=draw(text), serial_number=draw(text), test_id=draw(text),
        date=draw(st.one_of(st.just(""), st.datetimes().map(lambda d: d.isoformat()))),
        nominal_supply_pressure=draw(any_float), supply_fraction=draw(any_float), load_fraction=draw(any_float),
        leakage_setting=draw(any_float), oil_temperature=draw(any_float), sample_rate=draw(any_float),
        stimulus=draw(text), source_file=draw(text.filter(bool)), source_sha256=draw(text),
        resampled=draw(st.booleans()), extra=draw(st.dictionaries(text, json_value, max_size=4)),
    )
    return BenchRun(channels, metadata)


def _roundtrip(run: BenchRun, suffix: str, options: dict, units: str = "si") -> BenchRun:
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"run{suffix}"
        write_run(run, path, units=units, **options)
        back = read_run(path, validate=False)
        assert sorted(p.name for p in Path(folder).iterdir()) == [path.name]  # no temporary file left
    return back


@pytest.mark.parametrize(("suffix", "options"), FORMATS, ids=lambda v: v if isinstance(v, str) else str(v))
@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(run=bench_runs())
def test_si_values_and_metadata_come_back_exactly(suffix, options, run):
    if suffix == ".mf4":
        pytest.importorskip("asammdf")
    back = _roundtrip(run, suffix, options)
    assert back.metadata == run.metadata
    assert set(back.names) == set(run.names)
    for name in run.names:
        a, b = run[name], back[name]
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        assert a[~np.isnan(a)].tobytes() == b[~np.isnan(b)].tobytes(), name  # bit-exact, signed zeros included


@pytest.mark.parametrize(("suffix", "options"), FORMATS, ids=lambda v: v if isinstance(v, str) else str(v))
@settings(max_examples=10, deadline=None)
@given(run=bench_runs(elements=st.floats(-1e9, 1e9, allow_subnormal=False) | st.just(math.nan)))
def test_engineering_units_come_back_to_rounding(suffix, options, run):
    if suffix == ".mf4":
        pytest.importorskip("asammdf")
    back = _roundtrip(run, suffix, options, units="eng")
    assert back.metadata == run.metadata
    for name in run.names:
        a, b = run[name], back[name]
        assert np.array_equal(np.isnan(a), np.isnan(b)), name
        ok = ~np.isnan(a)
        # bar->Pa is x*1e5 after x/1e5, degC->K is x+273.15 after x-273.15: a few ulps, except near the offset
        atol = 1e-12 if name == "oil_temperature" else 1e-290  # (values below ~1e-305 go subnormal when scaled)
        np.testing.assert_allclose(b[ok], a[ok], rtol=1e-13, atol=atol)


def test_metadata_json_keeps_infinities_and_nan():
    meta = RunMetadata(supply_fraction=math.inf, load_fraction=-math.inf, source_file="x")
    run = BenchRun({"time": [0.0, 1.0], "position_command": [0, 0], "rod_position": [0, 0]}, meta)
    back = _roundtrip(run, ".parquet", {})
    assert back.metadata.supply_fraction == math.inf
    assert back.metadata.load_fraction == -math.inf
    assert math.isnan(back.metadata.oil_temperature)


def test_reading_fills_the_provenance_of_a_rig_file(tmp_path):
    from bench_data.checksums import sha256_file

    run = BenchRun({"time": [0.0, 0.01], "position_command": [0, 0], "rod_position": [0, 0]})
    path = write_run(run, tmp_path / "rig.csv")
    back = read_run(path)
    assert back.metadata.source_file == "rig.csv"
    assert back.metadata.source_sha256 == sha256_file(path)
    # a converted file keeps its original's provenance
    again = read_run(write_run(back, tmp_path / "copy.parquet"))
    assert again.metadata.source_file == "rig.csv"


def test_readers_return_channels_in_canonical_order(tmp_path):
    run = BenchRun({"rod_position": [1.0, 2.0], "p1": [1e5, 2e5], "time": [0.0, 0.1], "position_command": [0, 0]})
    back = read_run(write_run(run, tmp_path / "r.h5"), validate=False)
    assert back.names == ["time", "position_command", "rod_position", "p1"]
