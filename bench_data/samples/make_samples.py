"""Write the shipped sample bench files (deterministic: seeded, fixed metadata). Run from the repository root:

    .venv/bin/python -m bench_data.samples.make_samples

`runs/` holds valid runs readable with the base install (what `make demo` inspects); `extra/` holds files that need
something more: the MDF4 file (the `mdf` extra), a multi-rate HDF5 file (`--resample HZ`), and a rig file with
its own channel names (`--channel-map extra/rig_a_map.toml`).

The signals are synthetic but plausible for the seed's bench (5000 psi = 345 bar system): a position command,
the rod following it through a first-order lag, a spool opening proportional to the error, chamber pressures
that move apart with the error, two coil-current lanes in mA, a mode valve held open, oil at about 40 degC and a
by-pass flow equal to the leakage setting. They are for I/O and display, not for identification (the virtual
bench, `workbench.virtual_bench`, simulates the physics).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from bench_data.io import write_run
from bench_data.run import BenchRun, RunMetadata

HERE = Path(__file__).resolve().parent
SUPPLY = 345e5  # Pa, nominal (seed, section 2)
RETURN = 5e5  # Pa, a plausible return-line pressure
TAU = 0.03  # s, closed-loop lag of the rod behind the command (a ~5 Hz position loop)


def command(kind: str, t: np.ndarray) -> np.ndarray:
    """Position command, m: a 1 Hz +-10 mm sine, a 5 mm step at 0.2 s, or a +-20 mm/s ramp."""
    if kind == "sine":
        return 0.010 * np.sin(2 * np.pi * 1.0 * t)
    if kind == "step":
        return np.where(t >= 0.2, 0.005, 0.0)
    if kind == "ramp":
        return 0.020 * (t - t[0]) - 0.010
    raise ValueError(kind)


def synthetic_run(
    rng: np.random.Generator,
    stimulus: str = "sine",
    rate: float = 500.0,
    duration: float = 1.0,
    supply_fraction: float = 1.0,
    load_fraction: float = 0.0,
    leakage_setting: float = 0.0,
    test_id: str = "",
) -> BenchRun:
    """A plausible bench run in SI units, all draws from `rng`."""
    n = int(round(duration * rate))
    t = np.arange(n) / rate
    x_cmd = command(stimulus, t)
    rod = np.empty(n)
    rod[0] = x_cmd[0]
    alpha = 1.0 - np.exp(-1.0 / (rate * TAU))  # exact discretisation of the first-order lag
    for k in range(1, n):
        rod[k] = rod[k - 1] + alpha * (x_cmd[k - 1] - rod[k - 1])
    error = x_cmd - rod
    ps = SUPPLY * supply_fraction
    stall_dp = ps - RETURN
    dp = np.clip(load_fraction * stall_dp + 0.5 * stall_dp * np.tanh(error / 0.002), -stall_dp, stall_dp)
    noise = lambda scale: scale * rng.standard_normal(n)  # noqa: E731

    current = np.clip(8e-3 * np.tanh(error / 0.002), -10e-3, 10e-3)  # A, +-10 mA rated coils
    channels = {
        "time": t,
        "position_command": x_cmd,
        "rod_position": rod + noise(5e-6),
        "spool_position": 0.4e-3 * np.tanh(error / 0.002) + noise(2e-6),
        "p1": (ps + RETURN) / 2 + dp / 2 + noise(0.3e5),
        "p2": (ps + RETURN) / 2 - dp / 2 + noise(0.3e5),
        "supply_pressure": ps + noise(0.5e5),
        "return_pressure": RETURN + noise(0.1e5),
        "coil_current_1": current + noise(0.02e-3),
        "coil_current_2": current + noise(0.02e-3),
        "mode_valve_position": 2.0e-3 + noise(5e-6),
        "oil_temperature": 313.15 + 0.5 * t / max(duration, 1e-9) + noise(0.02),
        "bypass_flow": leakage_setting + noise(0.005 / 60e3),
    }
    if load_fraction:
        channels["load_force"] = load_fraction * 250e3 + noise(200.0)  # N, 250 kN stall force (plausible)
    metadata = RunMetadata(
        part_number="EHSA-A350-P", serial_number="SN-0042", test_id=test_id, date="2026-12-01T09:00:00+00:00",
        supply_fraction=supply_fraction, load_fraction=load_fraction, leakage_setting=leakage_setting,
        oil_temperature=float(np.mean(channels["oil_temperature"])), sample_rate=rate,
        stimulus=f"{stimulus} (synthetic sample)", extra={"stroke": 0.100},
    )
    return BenchRun(channels, metadata)


def _sidecar_csv(run: BenchRun, path: Path) -> None:
    """A CSV without units in its header and a `<name>.toml` sidecar giving units and metadata."""
    from bench_data.channels import CHANNELS
    from bench_data.units import from_si

    names = run.names
    cols = [from_si(run[n], CHANNELS[n].eng_unit) for n in names]
    rows = "\n".join(",".join(f"{v:.8g}" for v in row) for row in zip(*cols, strict=True))
    path.write_text(",".join(names) + "\n" + rows + "\n", encoding="utf-8")
    meta = run.metadata
    lines = ["# Units of the columns of the CSV file next to this one, and the run metadata.", "[channels]"]
    lines += [f'{n} = {{ unit = "{CHANNELS[n].eng_unit}" }}' for n in names]
    lines += ["", "[metadata]", f'serial_number = "{meta.serial_number}"', f'test_id = "{meta.test_id}"',
              f'date = "{meta.date}"', 'nominal_supply_pressure = "345 bar"',
              f"supply_fraction = {meta.supply_fraction}", f'stimulus = "{meta.stimulus}"']
    path.with_suffix(".toml").write_text("\n".join(lines) + "\n", encoding="utf-8")


def _waveform_tdms(run: BenchRun, path: Path) -> None:
    """A TDMS file as NI LabVIEW writes it: waveform channels (wf_increment, no time channel), units in
    `unit_string`, run facts as root properties."""
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    from bench_data.channels import CHANNELS
    from bench_data.units import from_si

    meta = run.metadata
    root = RootObject(properties={
        "name": meta.test_id, "serial_number": meta.serial_number, "part_number": meta.part_number,
        "test_id": meta.test_id, "supply_fraction": meta.supply_fraction, "leakage_setting": meta.leakage_setting,
        "stimulus": meta.stimulus, "operator": "bench 3",
    })
    objects = [root, GroupObject("Acquisition")]
    step = float(run.time[1] - run.time[0])
    for n in run.names:
        if n == "time":
            continue
        props = {"unit_string": CHANNELS[n].eng_unit, "wf_increment": step, "wf_start_offset": 0.0}
        objects.append(ChannelObject("Acquisition", n, from_si(run[n], CHANNELS[n].eng_unit), properties=props))
    with TdmsWriter(str(path)) as writer:
        writer.write_segment(objects)


def _multirate_hdf5(fast: BenchRun, path: Path) -> None:
    """An HDF5 file with a fast group (1 kHz loop signals) and a slow group (10 Hz plant signals)."""
    import h5py

    from bench_data.channels import CHANNELS
    from bench_data.units import from_si

    slow_names = ("oil_temperature", "supply_pressure", "bypass_flow")
    every = int(round(fast.sample_rate / 10.0))
    with h5py.File(path, "w") as fh:
        fh.attrs["serial_number"] = fast.metadata.serial_number
        fh.attrs["test_id"] = fast.metadata.test_id
        for group, names, stride in (("fast", [n for n in fast.names if n not in slow_names], 1),
                                     ("slow", ["time", *slow_names], every)):
            g = fh.create_group(group)
            for n in names:
                ds = g.create_dataset(n, data=from_si(fast[n][::stride], CHANNELS[n].eng_unit))
                ds.attrs["unit"] = CHANNELS[n].eng_unit


def _rig_csv(run: BenchRun, path: Path) -> None:
    """A CSV with the rig's own channel names and a raw 0-10 V supply-pressure transducer (see rig_a_map.toml)."""
    cols = {
        "Zeit": run.time, "SOLL_POS": run["position_command"] * 1e3, "LVDT_ROD": run["rod_position"] * 1e3,
        "P_A": run["p1"] / 1e5, "P_B": run["p2"] / 1e5, "PT_SUP_V": run["supply_pressure"] / 1e5 / 50.0,
        "I_SV1": run["coil_current_1"] * 1e3, "T_OIL": run["oil_temperature"] - 273.15,
    }
    rows = "\n".join(",".join(f"{v:.8g}" for v in row) for row in zip(*cols.values(), strict=True))
    path.write_text(",".join(cols) + "\n" + rows + "\n", encoding="utf-8")


RIG_A_MAP = """# Channel map of rig A (German channel names; the supply transducer gives 0-10 V for 0-500 bar).
[channels]
"Zeit" = { name = "time", unit = "s" }
"SOLL_POS" = { name = "position_command", unit = "mm" }
"LVDT_ROD" = { name = "rod_position", unit = "mm" }
"P_A" = { name = "p1", unit = "bar" }
"P_B" = { name = "p2", unit = "bar" }
"PT_SUP_V" = { name = "supply_pressure", unit = "bar", scale = 50.0 }
"I_SV1" = { name = "coil_current_1", unit = "mA" }
"T_OIL" = { name = "oil_temperature", unit = "degC" }

[metadata]
part_number = "EHSA-A350-P"
serial_number = "SN-0042"
test_id = "rigA-001"
nominal_supply_pressure = "5000 psi"
supply_fraction = 0.95
"""


def main(folder: Path = HERE) -> list[Path]:
    """Write every sample file under `folder` (`runs/` and `extra/`); returns their paths."""
    runs, extra = folder / "runs", folder / "extra"
    runs.mkdir(parents=True, exist_ok=True)
    extra.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(20261214)
    leak = 3.03 / 60e3  # m^3/s: the seed's average detected leakage, 3.03 L/min
    written = []

    def put(path: Path, run: BenchRun, **kw) -> None:
        write_run(run, path, **kw)
        written.append(path)

    put(runs / "nominal_sine.parquet", synthetic_run(rng, "sine", test_id="T01-nominal"))
    supply90 = synthetic_run(rng, "sine", duration=0.8, supply_fraction=0.9, test_id="T02-supply90")
    put(runs / "supply90_sine.csv", supply90, units="eng")
    put(runs / "load30_ramp.mat", synthetic_run(rng, "ramp", load_fraction=0.3, test_id="T03-load30"), units="eng")
    put(runs / "load60_sine_v73.mat", synthetic_run(rng, "sine", load_fraction=0.6, test_id="T04-load60"),
        mat_version="7.3")
    put(runs / "leak_sine.h5", synthetic_run(rng, "sine", leakage_setting=leak, test_id="T05-leak"), units="eng")
    step = synthetic_run(rng, "step", supply_fraction=0.85, test_id="T06-step")
    _sidecar_csv(step, runs / "step_sidecar.csv")
    waveform = synthetic_run(rng, "sine", leakage_setting=leak, test_id="T07-waveform")
    _waveform_tdms(waveform, runs / "leak_waveform.tdms")
    written += [runs / "step_sidecar.csv", runs / "step_sidecar.toml", runs / "leak_waveform.tdms"]
    try:
        put(extra / "nominal_sine.mf4", synthetic_run(rng, "sine", test_id="T08-mdf"), units="eng")
    except Exception as err:  # noqa: BLE001 (asammdf missing: the other samples are still useful)
        print(f"skipped extra/nominal_sine.mf4: {err}")
    _multirate_hdf5(synthetic_run(rng, "sine", rate=1000.0, test_id="T09-multirate"), extra / "multirate.h5")
    _rig_csv(synthetic_run(rng, "sine", supply_fraction=0.95), extra / "rig_a.csv")
    (extra / "rig_a_map.toml").write_text(RIG_A_MAP, encoding="utf-8")
    written += [extra / "multirate.h5", extra / "rig_a.csv", extra / "rig_a_map.toml"]
    return written


if __name__ == "__main__":
    for p in main():
        print(f"{p.relative_to(HERE)}  {p.stat().st_size / 1024:.1f} kB")
