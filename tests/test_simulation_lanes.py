"""Controller lane failures (inputs `lane_1_health`, `lane_2_health`: 1 = healthy, 0 = failed lane).

A failed lane's driver gives no voltage: the coil it drives decays to zero current and its command is ignored;
the other lane carries on with half the torque-motor authority. Healthy lanes leave every signal bit for bit
what it was before the inputs existed (the shipped reference campaign, generated before, is reproduced).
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


def test_healthy_lanes_reproduce_a_reference_run_generated_before_the_lane_inputs(tmp_path):
    """The first run of the shipped reference campaign, regenerated as `make_reference` does, matches the shipped
    file (the model then had no lane inputs; a healthy lane multiplies by exactly 1.0).

    Bit-identity is a same-machine promise (compiler, libm and BLAS differ elsewhere), so the channels are
    compared with a stated tolerance: a sample may differ by at most one ADC step, and at most 5 % of the samples
    of a channel may differ at all. Another compiler or libm moves the integration by about its tolerance (rtol
    1e-6: ~20 Pa on 200 bar), which flips the 763 Pa ADC level of p1 on ~1 % of the samples (measured here
    between the shipped files and code compiled with -ffp-contract=off).
    Unquantised channels (time, the command) must agree to 1e-9 of their range.
    """
    from bench_data.io import read_run
    from workbench.virtual_bench import campaign as cmp
    from workbench.virtual_bench.make_reference import CONFIG, REFERENCE_DIR, SEED, SETTINGS, UNIT_SEED
    from workbench.virtual_bench.units import draw_unit

    unit = draw_unit(UNIT_SEED)
    runs = cmp.plan_for(CONFIG, SETTINGS["pressures"], SETTINGS["loads"], SETTINGS["leakages"],
                        SETTINGS["duration"], SETTINGS["leakage_pressures"])
    shipped = cmp.read_manifest(REFERENCE_DIR)["runs"][0]
    state = cmp.draw_bench_state(CONFIG.acquisition, CONFIG.bench, np.random.default_rng(cmp.bench_seed(SEED)))
    task = cmp.CampaignTask(unit.params, CONFIG.method, CONFIG, state, SEED, "lanes-test")
    out = task(index=0, file=shipped["file"], settings=dataclasses.asdict(runs[0]),
               metadata={"serial_number": unit.serial_number, "part_number": cmp.PART_NUMBER,
                         "extra": {"campaign_seed": SEED}})
    (tmp_path / shipped["file"]).write_bytes(out["data"])
    new, old = read_run(tmp_path / shipped["file"]), read_run(REFERENCE_DIR / shipped["file"])
    assert new.names == old.names and len(new) == len(old)
    for name in old.names:
        step = old.metadata.extra.get(f"adc_lsb_{name}")
        diff = np.abs(new[name] - old[name])
        if step is None:
            assert np.max(diff) <= 1e-9 * (float(np.ptp(old[name])) or 1.0), name
        else:
            assert np.max(diff) <= 1.01 * step and np.mean(diff > 0) <= 0.05, name
    assert sha256_file(REFERENCE_DIR / shipped["file"]) == shipped["sha256"]  # the shipped file is as recorded
