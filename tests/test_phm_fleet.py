"""The fleet database (phm.fleet, `workbench phm fleet`): folder schema, determinism, resume, bad configs."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from bench_data.errors import BadInputError
from phm.features import FEATURES
from phm.fleet import (
    DEFAULT_CONFIG,
    FAULT_MODES,
    QUICK_CONFIG,
    FleetConfig,
    check_config,
    fault_flight_plan,
    fleet_points,
    fleet_to_folder,
    reference_unit,
    run_fleet,
    window_starts,
)
from workbench.cli import main

#: A tiny campaign: one actuator, one flight of 1.2 s windows, the fault database off (~1 s per flight).
TINY = {"seed": 5, "actuators": 1, "flight_hours": 1.0, "windows": {"length_s": 1.2},
        "faults": {"actuators": 0}}


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def test_shipped_configs_validate():
    default = FleetConfig.from_toml(DEFAULT_CONFIG)
    assert default.actuators == 10 and default.flight_hours >= 500.0
    assert set(default.faults.levels) == set(FAULT_MODES)
    quick = FleetConfig.from_toml(QUICK_CONFIG)
    assert quick.actuators == 3 and quick.faults.actuators == 1
    plan = fault_flight_plan(quick)
    assert len(plan) == 1 + 7 * 3 and plan[0] == ("healthy", "none", 0.0)
    assert [p["kind"] for p in fleet_points(quick, reference_unit())].count("faults") == 8


def test_windows_cover_every_phase():
    from workbench.simulation.flight import draw_flight

    f = draw_flight(1)
    starts = window_starts(f, 2, 4.0)
    assert [s[0] for s in starts] == [p for p in ("takeoff", "climb", "cruise", "descent", "approach", "landing")
                                      for _ in range(2)]
    for name, t0, slice_s in starts:
        ph = f.phase(name)
        assert ph.start <= t0 and t0 + 4.0 <= ph.end + 1e-9 and slice_s == pytest.approx(ph.duration / 2)


def test_window_counts_per_phase():
    from workbench.simulation.flight import draw_flight

    f = draw_flight(1)
    starts = window_starts(f, {"cruise": 4, "descent": 2}, 3.0)
    counts = {p: [s[0] for s in starts].count(p) for p in ("takeoff", "climb", "cruise", "descent", "approach",
                                                            "landing")}
    assert counts == {"takeoff": 1, "climb": 1, "cruise": 4, "descent": 2, "approach": 1, "landing": 1}
    cruise = [t0 for name, t0, _ in starts if name == "cruise"]
    ph = f.phase("cruise")
    np.testing.assert_allclose(cruise, ph.start + (np.arange(4) + 0.5) * ph.duration / 4 - 1.5)  # slice centres
    assert FleetConfig.from_toml(DEFAULT_CONFIG).windows.per_phase == {"cruise": 4, "descent": 2}


def test_folder_schema_and_same_seed_same_bytes(tmp_path):
    cfg = FleetConfig.validated(TINY)
    a, b = tmp_path / "a", tmp_path / "b"
    summary = fleet_to_folder(cfg, a, scheduler="inline", progress=False)
    fleet_to_folder(cfg, b, scheduler="inline", progress=False)
    for name in ("features.parquet", "flights.parquet", "truth.parquet"):
        assert _sha(a / name) == _sha(b / name)
    feats = pq.read_table(a / "features.parquet").to_pandas()
    assert list(feats.columns) == ["actuator", "flight", "window", "phase", "t_fh", "campaign",
                                   "oil_temperature_c", *FEATURES]
    # each window's oil temperature is the flight's lumped thermal model at the window's start
    from workbench.simulation.flight import draw_flight
    seed = int(pq.read_table(a / "flights.parquet").to_pandas()["seed"].iloc[0])
    t_s = (feats["t_fh"].to_numpy() - 0.0) * 3600.0
    np.testing.assert_allclose(feats["oil_temperature_c"], draw_flight(seed).oil_temperature(t_s) - 273.15,
                               rtol=0, atol=1e-9)
    assert feats["phase"].tolist() == ["takeoff", "climb", "cruise", "descent", "approach", "landing"]
    assert (feats["campaign"] == "wear").all() and np.all(np.diff(feats["t_fh"]) > 0)
    flights = pq.read_table(a / "flights.parquet").to_pandas()
    for col in ("actuator", "flight", "campaign", "t_fh_start", "duration_h", "ground_temperature_c", "seed"):
        assert col in flights.columns
    assert 6.0 <= flights["duration_h"].iloc[0] <= 10.0
    truth = pq.read_table(a / "truth.parquet").to_pandas()
    assert list(truth.columns) == ["actuator", "flight", "campaign", "fault_mode", "severity", "severity_level",
                                   "gap_um", "leak_lpm_270bar"]
    assert truth["fault_mode"].tolist() == ["healthy"] and truth["severity_level"].tolist() == ["none"]
    manifest = json.loads((a / "manifest.json").read_text())
    assert manifest["kind"] == "phm-fleet"
    written = json.loads((a / "summary.json").read_text())
    assert written["features"] == list(FEATURES) and written["t_eol_fh"] == [None]
    assert summary["actuators"] == 1 and (a / "feature_trend.svg").exists() and (a / "leakage_growth.png").exists()
    assert not (tmp_path / ".a.sweep").exists()  # the task store is removed once the folder is complete


def test_wear_advances_the_gap_by_archard(tmp_path):
    """An accelerated Archard coefficient: the gap grows flight by flight, the growth proportional to k."""
    slow = dict(TINY, flight_hours=14.0, wear={"archard_mean": 1e-7, "archard_spread": 0.0})
    fast = dict(slow, wear={"archard_mean": 2e-7, "archard_spread": 0.0})
    out = []
    for cfg in (slow, fast):
        data = run_fleet(FleetConfig.validated(cfg), tmp_path / "store", scheduler="inline", progress=False)
        out.append(data["truth"]["gap_um"])
    g1, g2 = out
    assert len(g1) >= 2 and np.all(np.diff(g1) > 0)
    # gap per flight: mean over its windows; growth after the first window of flight 0 scales with k (the duty
    # changes a little with the gap, so within 5 %)
    assert (g2[-1] - g2[0]) == pytest.approx(2 * (g1[-1] - g1[0]), rel=0.05)


def test_killed_run_resumes_with_the_same_tables(tmp_path):
    cfg = FleetConfig.validated(dict(TINY, actuators=2))
    store = tmp_path / "store"
    full = run_fleet(cfg, store, scheduler="inline", progress=False)
    # a run killed after its first task was stored: the other task's record is missing
    records = sorted(store.glob("*.pkl"))
    assert len(records) == 2
    records[1].unlink()
    resumed = run_fleet(cfg, store, scheduler="inline", progress=False)
    assert resumed["sweep"] == {"done": 1, "skipped": 1, "failed": 0}
    for name in ("features", "flights", "truth"):
        for col, values in full[name].items():
            np.testing.assert_array_equal(resumed[name][col], values)


@pytest.mark.parametrize(("change", "message"), [
    ({"flight_hourz": 3.0}, "flight_hourz: unknown key"),
    ({"flight_hours": -5.0}, "flight_hours: Input should be greater than 0"),
    ({"windows": {"per_phase": {"cruising": 2}}}, "windows.per_phase: unknown phase 'cruising' (phases: takeoff, "
                                                  "climb, cruise, descent, approach, landing)"),
    ({"windows": {"per_phase": {"cruise": 0}}}, "windows.per_phase: cruise: needs 1 to 100 windows, got 0"),
    ({"wear": {"eol_leak_lpm_270bar": 0.05}}, "wear.eol_leak_lpm_270bar: 0.05 L/min is not above the base unit's "
                                              "healthy leakage"),
    ({"faults": {"levels": {**FleetConfig().faults.levels, "magnets": [0.1, 0.5, 0.95]}}},
     "faults.levels.magnets: severe severity 0.95 (fraction of magnet flux lost) is outside the fault's range"),
])
def test_bad_config_one_line_exit_2_nothing_written(tmp_path, capsys, change, message):
    import tomllib

    data = tomllib.loads(QUICK_CONFIG.read_text())
    for key, value in change.items():
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    cfg = tmp_path / "fleet.toml"
    cfg.write_text(_toml(data))
    out = tmp_path / "out"
    rc = main(["phm", "fleet", "--config", str(cfg), "--out", str(out)])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and message in err, err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fleet.toml"]  # nothing written, no store


def test_quick_and_config_are_exclusive(tmp_path, capsys):
    rc = main(["phm", "fleet", "--quick", "--config", str(DEFAULT_CONFIG), "--out", str(tmp_path / "o")])
    assert rc == 2 and "give either --quick or --config" in capsys.readouterr().err


def test_impossible_base_geometry_is_refused():
    base = reference_unit().replace(spool_diameter=3.5e-3)
    with pytest.raises(BadInputError, match="params: impossible geometry: spool_port_width"):
        check_config(FleetConfig(), base)


def _toml(data: dict, prefix: str = "") -> str:
    lines, tables = [], []
    for k, v in data.items():
        if isinstance(v, dict):
            tables.append((k, v))
        else:
            lines.append(f"{k} = {json.dumps(v)}")
    text = "\n".join(lines) + "\n"
    for k, v in tables:
        text += f"\n[{prefix}{k}]\n" + _toml(v, f"{prefix}{k}.")
    return text


def test_leakage_actuators_extend_the_healthy_and_leakage_flights():
    """faults.leakage_actuators: the first `actuators` fly every mode, the next ones only healthy and leakage."""
    base = reference_unit()
    cfg = dict(TINY, actuators=4, faults={"actuators": 1, "leakage_actuators": "all"})
    faults = [(p["actuator"], p["mode"]) for p in fleet_points(FleetConfig.validated(cfg), base)
              if p["kind"] == "faults"]
    assert faults == [(0, "healthy"), *[(0, m) for m in FAULT_MODES],
                      *[(a, m) for a in (1, 2, 3) for m in ("healthy", "internal_leakage")]]
    two = dict(cfg, faults={"actuators": 1, "leakage_actuators": 2})
    assert [p["actuator"] for p in fleet_points(FleetConfig.validated(two), base) if p["kind"] == "faults"
            ][-2:] == [1, 1]
    default = [p for p in fleet_points(FleetConfig.validated(dict(TINY, actuators=4, faults={"actuators": 1})),
                                       base) if p["kind"] == "faults"]
    assert {p["actuator"] for p in default} == {0}  # unset: the same actuators as every mode
    with pytest.raises(BadInputError, match=r"faults\.leakage_actuators"):
        FleetConfig.validated(dict(cfg, faults={"leakage_actuators": -1}))
