"""Controller lane failures (inputs `lane_1_health`, `lane_2_health`: 1 = healthy, 0 = failed lane).

A failed lane's driver gives no voltage: the coil it drives decays to zero current and its command is ignored;
the other lane carries on with half the torque-motor authority. Healthy lanes leave every signal what it was
before the inputs existed (the shipped reference campaign, generated before, is reproduced within the stated
cross-machine tolerance).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from bench_data.checksums import sha256_file
from workbench.model import ModelConfig, ParameterSet, build_model
from workbench.simulation import InputSignals, builtin_scenario, simulate, smooth_step
from workbench.simulation.inputs import knot_grid

MODEL = build_model(ModelConfig())
NOMINAL = ParameterSet.nominal()
TARGET = 0.2 * NOMINAL["stroke_half"]  # the built-in step


def _coil_rates(x, z, u):
    """(di1/dt, di2/dt) [A/s] and the outputs at one point."""
    rates = np.asarray(MODEL.f_ode(x, z, u, NOMINAL.values)).ravel() * MODEL.state_scales
    return rates[MODEL.state_index("i1")], rates[MODEL.state_index("i2")], MODEL.outputs(x, z, u, NOMINAL)


def test_a_failed_lane_drives_its_coil_to_zero_and_leaves_the_other_coil_as_it_was():
    x, z = MODEL.initial_state(NOMINAL, MODEL.inputs(position_command=2e-3))
    x = x.copy()
    x[MODEL.state_index("x_rod")] -= 0.1  # 1 mm (scaled by 1e-2 m) short of the command: 2 mA of demand
    x[MODEL.state_index("i1")], x[MODEL.state_index("i2")] = 0.6, 0.4  # 6 and 4 mA (scaled by 1e-2 A)
    i1, i2 = 6e-3, 4e-3
    rs, ls = NOMINAL["coil_resistance"], NOMINAL["coil_inductance"]
    healthy = _coil_rates(x, z, MODEL.inputs(position_command=2e-3))
    for failed, (k, i) in ((1, (0, i1)), (2, (1, i2))):
        u = MODEL.inputs(position_command=2e-3, **{f"lane_{failed}_health": 0.0})
        rates = _coil_rates(x, z, u)
        assert rates[k] == pytest.approx(-rs * i / ls, rel=1e-12)  # no voltage: L di/dt = -R i (Eq. 1)
        assert rates[1 - k] == healthy[1 - k]  # the other lane carries on unchanged
        assert rates[2]["current_demand"] == healthy[2]["current_demand"] > 1e-3
    # healthy: both coils on the one driver voltage V (the coils in parallel, Eq. 1)
    v = ls * healthy[1] + rs * i2
    assert ls * healthy[0] + rs * i1 == pytest.approx(v, rel=1e-12)
    assert v == pytest.approx(rs * healthy[2]["current_demand"], rel=1e-3)  # the driver's law, below its limit


@pytest.fixture(scope="module")
def steps():
    scenario = builtin_scenario("step", 0.8, half_stroke=NOMINAL["stroke_half"])
    runs = {}
    for health in ((1.0, 1.0), (1.0, 0.0), (0.0, 1.0)):
        lanes = {"lane_1_health": health[0], "lane_2_health": health[1]}
        runs[health] = simulate(MODEL, NOMINAL, dataclasses.replace(scenario, extra_inputs=lanes), method="idas",
                                rate=1000.0)
    return runs


def _rise_time(result) -> float:
    """Time from the step (0.1 s) to 90 % of it."""
    return float(result.time[np.argmax(result["rod_position"] > 0.9 * TARGET)] - 0.1)


@pytest.mark.parametrize("failed", [1, 2])
def test_the_actuator_tracks_a_step_on_the_remaining_lane_at_reduced_authority(steps, failed):
    healthy = steps[1.0, 1.0]
    run = steps[(0.0, 1.0) if failed == 1 else (1.0, 0.0)]
    assert np.max(np.abs(run[f"coil_current_{failed}"])) < 1e-12  # the failed lane's coil carries nothing
    assert np.max(np.abs(run[f"coil_current_{3 - failed}"])) > 0.9 * NOMINAL["current_limit"]
    # settles on the command (within the dead-band) with the one lane
    assert abs(run["rod_position"][-1] - TARGET) < NOMINAL["controller_deadband"]
    # half the torque per ampere: about half the spool opening at the current limit, about twice the rise time
    assert 1.6 < _rise_time(run) / _rise_time(healthy) < 2.4


def test_a_lane_failing_in_flight_hands_over_to_the_other_lane_without_losing_the_position():
    t = knot_grid(0.6, 5e-4)
    cmd = smooth_step(t, 0.05, TARGET, 5e-3)
    lane_2 = 1.0 - smooth_step(t, 0.4, 1.0, 2e-3)  # lane 2 fails at 0.4 s, the rod held at the command
    run = simulate(MODEL, NOMINAL, InputSignals(t, {"position_command": cmd, "lane_2_health": lane_2}),
                   method="idas", rate=2000.0)
    after = run.time > 0.42  # 20 coil time constants (L/R = 0.5 ms) after the failure
    before = (run.time > 0.3) & (run.time < 0.4)
    assert np.max(np.abs(run["coil_current_2"][after])) < 1e-6 * np.max(np.abs(run["coil_current_2"][before]))
    assert np.max(np.abs(run["rod_position"][after] - TARGET)) < 0.05 * TARGET  # a small dip, no runaway
    assert abs(run["rod_position"][-1] - TARGET) < NOMINAL["controller_deadband"]


#: Cross-machine tolerance against the shipped reference data (bench_data/reference/README.md): an acquired
#: (quantised) channel may differ by one ADC step in at most this fraction of its samples (a value within a
#: rounding error of a code boundary is coded either way; plus the float32 rounding of the stored value);
#: everything else agrees to 1e-9 of its range.
ADC_FLIP_FRACTION = 0.05


def reference_deviations(new_file, shipped_file) -> list[str]:
    """What separates a regenerated reference run from the shipped one, beyond the stated tolerance."""
    import json

    import pyarrow.parquet as pq

    new, old = pq.read_table(new_file), pq.read_table(shipped_file)
    meta_new, meta_old = (json.loads(t.schema.metadata[b"bench_data.metadata"]) for t in (new, old))
    lsb = {k.removeprefix("adc_lsb_"): v for k, v in meta_old["extra"].items() if k.startswith("adc_lsb_")}
    found = [] if new.schema.names == old.schema.names else [f"channels {new.schema.names} != {old.schema.names}"]
    for name in old.schema.names:
        a, b = new[name].to_numpy(), old[name].to_numpy()
        diff = np.abs(a - b)
        if name in lsb:
            flips = np.count_nonzero(diff)
            step = lsb[name] + 2 * float(np.spacing(np.float32(np.max(np.abs(b)))))  # values are float32-exact
            if diff.max() > step or flips > ADC_FLIP_FRACTION * diff.size:
                found.append(f"{name}: {flips} samples differ, by up to {diff.max() / lsb[name]:.3g} ADC steps")
        elif diff.max() > 1e-9 * max(np.ptp(b), np.max(np.abs(b)), 1e-300):
            found.append(f"{name}: differs by up to {diff.max():.3g}")
    extra_new, extra_old = meta_new.pop("extra"), meta_old.pop("extra")
    if meta_new != meta_old:
        found.append("metadata differs")
    for key, value in extra_old.items():
        # the technician's steady readings are means of quantised channels: within one ADC step of delta_p
        tol = lsb["delta_p"] if key == "leakage_delta_p_steady" else 1e-9 * abs(value) if value else 0.0
        other = extra_new.get(key)
        same = other == value or (isinstance(value, float) and isinstance(other, float)
                                  and abs(other - value) <= tol)
        if not same:
            found.append(f"metadata extra.{key}: {other!r} != {value!r}")
    return found


def test_healthy_lanes_reproduce_a_reference_run_generated_before_the_lane_inputs(tmp_path):
    """The first run of the shipped reference campaign, regenerated as `make_reference` does, matches the
    shipped file within the stated cross-machine tolerance (the model then had no lane inputs; a healthy lane
    multiplies by exactly 1.0). Bit identity is the promise on one machine and software only, tested by
    test_virtual_bench_campaign; across machines numpy's SIMD kernels for sin/cos/exp differ in the last bit
    (the position command differs by ~1e-20 m here) and a value on an ADC code boundary may round either way."""
    from workbench.virtual_bench import campaign as cmp
    from workbench.virtual_bench.make_reference import CONFIG, REFERENCE_DIR, SEED, SETTINGS, UNIT_SEED
    from workbench.virtual_bench.units import draw_unit

    unit = draw_unit(UNIT_SEED)
    runs = cmp.plan_for(CONFIG, SETTINGS["pressures"], SETTINGS["loads"], SETTINGS["leakages"],
                        SETTINGS["duration"], SETTINGS["leakage_pressures"])
    shipped = cmp.read_manifest(REFERENCE_DIR)["runs"][0]
    state = cmp.draw_bench_state(CONFIG.acquisition, CONFIG.bench, np.random.default_rng(cmp.bench_seed(SEED)))
    job = {"index": 0, "settings": runs[0], "config": CONFIG, "state": state, "seed": SEED,
           "folder": str(tmp_path), "file": shipped["file"],
           "metadata": {"serial_number": unit.serial_number, "part_number": cmp.PART_NUMBER,
                        "extra": {"campaign_seed": SEED}}}
    cmp._init_worker(unit.params, CONFIG.method)
    cmp._run_one(job)
    assert sha256_file(REFERENCE_DIR / shipped["file"]) == shipped["sha256"]  # the shipped file is intact
    assert reference_deviations(tmp_path / shipped["file"], REFERENCE_DIR / shipped["file"]) == []


def test_the_reference_tolerance_can_fail(tmp_path):
    """The comparison refuses a run that differs by more than the tolerance (one ADC step more in p1)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    from workbench.virtual_bench.make_reference import REFERENCE_DIR

    shipped = REFERENCE_DIR / "run_00_s085_l00_q0p00.parquet"
    table = pq.read_table(shipped)
    assert reference_deviations(shipped, shipped) == []
    lsb = 762.9510948348211  # adc_lsb_p1 of the run's metadata, Pa
    p1 = table["p1"].to_numpy().copy()
    p1[::10] += 2 * lsb
    changed = tmp_path / "changed.parquet"
    pq.write_table(table.set_column(table.schema.get_field_index("p1"), "p1", pa.array(p1)), changed)
    assert reference_deviations(changed, shipped) == ["p1: 900 samples differ, by up to 2 ADC steps"]
