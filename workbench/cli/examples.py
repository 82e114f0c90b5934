"""The examples of every command's `--help`, the one list: shown in the help (`polish`) and run, as written,
from the repository root by `tests/test_usability_examples.py` (the ones marked slow only when asked for).

Each command path ("bench inspect") maps to examples: (command line, what it does, slow). The lines use only
files the repository ships or that an earlier example of the list wrote (under `out/`), in list order.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Example:
    """One help example: the command line as typed, what it shows, and whether it takes more than ~20 s."""

    line: str
    what: str
    slow: bool = False


REF = "bench_data/reference"
RUN = f"{REF}/run_10_s100_l30_q0p00.parquet"
SAMPLES = "bench_data/samples"

#: command path -> its examples, in the order a session runs them (later ones may read earlier outputs).
EXAMPLES: dict[str, tuple[Example, ...]] = {
    "bench channels": (
        Example(f"workbench bench channels {SAMPLES}/extra/rig_a.csv",
                "a rig's own channel names: units, rates, a starter channel map"),
        Example(f"workbench bench channels {SAMPLES}/runs/leak_waveform.tdms --map-out out/tdms_map.toml",
                "a TDMS file's groups and channels; the starter map written to a file"),
    ),
    "bench inspect": (
        Example(f"workbench bench inspect {SAMPLES}/runs", "every shipped sample format, one folder"),
        Example(f"workbench bench inspect {SAMPLES}/extra/rig_a.csv --channel-map {SAMPLES}/extra/rig_a_map.toml",
                "a rig file read through its channel map"),
        Example(f"workbench bench inspect {REF} --out out/inspect",
                "the reference campaign, written as a result folder for a report"),
    ),
    "bench convert": (
        Example(f"workbench bench convert {SAMPLES}/extra/rig_a.csv out/rig_a.parquet "
                f"--channel-map {SAMPLES}/extra/rig_a_map.toml",
                "a rig's CSV with its own names to the canonical Parquet"),
        Example(f"workbench bench convert {SAMPLES}/runs/nominal_sine.parquet out/nominal_sine.csv --units eng",
                "Parquet to CSV in bar, mm, mA, degC"),
    ),
    "bench generate": (
        Example('workbench bench generate --unit 7 --pressures 100 --loads 30 --leakages "0,3 L/min" '
                "--duration 8s --out out/campaign",
                "a small campaign of unit 7 on the virtual bench (2 runs, a result folder)"),
    ),
    "simulate": (
        Example('workbench simulate --scenario step --duration 0.5s --fault leakage="3.03 L/min @ 270 bar" '
                "--out out/sim-step", "a step with a leaky seal given as a flow at 270 bar"),
        Example('workbench simulate --scenario sine --duration 1s --fault leakage="23.4 um" --signals all '
                "--out out/sim-sine", "the same leakage as a seal gap; every internal signal written"),
    ),
    "linearize": (
        Example('workbench linearize --at "ps=345 bar, load=30 %, x=0 mm, leak=3.03 L/min" --out out/lin',
                "pressure gain, hydraulic mode and margins at one operating point"),
        Example('workbench linearize --at "ps=345 bar, load=30 %" --sweep "leak=0:6 L/min:4" --out out/lin-sweep',
                "the same along a leakage sweep"),
    ),
    "fit": (
        Example(f"workbench fit {RUN} --params magnet_flux --out out/fit-one",
                "one run, one parameter (seconds on a quiet machine, a minute when it is busy)", slow=True),
        Example(f"workbench fit {REF} --holdout run_13_s100_l30_q2p00 --out out/fit",
                "the whole reference campaign (about 40 s on a quiet machine)", slow=True),
    ),
    "report": (
        Example("workbench report out/inspect out/lin --out out/report.pdf",
                "a PDF report of the inspection and the linear analysis"),
    ),
    "export-fmu": (
        Example("workbench export-fmu --out out/unit.fmu --no-check",
                "the nominal unit as an FMI 3.0 FMU (needs a C compiler and FMPy)", slow=True),
    ),
    "design-test": (
        Example("workbench design-test --parameters magnet_flux,feedback_spring_stiffness --out out/design",
                "a D-optimal bench sequence as long as the seed's standard one, written as a campaign file "
                "(minutes)", slow=True),
    ),
    "doe run": (
        Example("workbench doe run examples/bench_grid.toml --out out/bench_grid --workers 2",
                "the seed's 48-point bench grid (a few minutes on 2 cores)", slow=True),
    ),
    "doe status": (
        Example("workbench doe status out/bench_grid", "how far the sweep got", slow=True),
    ),
    "doe analyze": (
        Example("workbench doe analyze out/bench_grid", "main effects and interactions", slow=True),
    ),
    "phm fleet": (
        Example("workbench phm fleet --quick --out out/fleet", "the reduced fleet of phm/fleet_quick.toml",
                slow=True),
    ),
    "phm diagnose": (
        Example("workbench phm diagnose out/fleet --out out/diagnosis", "detection and classification",
                slow=True),
    ),
    "phm prognose": (
        Example("workbench phm prognose out/diagnosis --particles 1000 --out out/prognosis",
                "RUL predictions and their scores", slow=True),
    ),
    "demo": (
        Example("workbench demo --quick --out out/demo-quick",
                "the whole chain on a subset and a 3-actuator fleet (a few minutes on 2 cores)", slow=True),
        Example("workbench demo", "the whole chain on the reference campaign and the default fleet (the fleet "
                "alone takes several minutes on 2 cores)", slow=True),
    ),
}


def epilog(command: str) -> str | None:
    """The examples block of a command's help ("Examples (from the repository root): ..."), None if none."""
    examples = EXAMPLES.get(command)
    if not examples:
        return None
    lines = ["Examples (from the repository root):"]
    for ex in examples:
        lines += [f"  {ex.line}", f"      {ex.what}"]
    lines += ["", "-q (only results and errors) and -v (more detail) work before or after the command."]
    return "\b\n" + "\n".join(lines)


#: Placeholders of options that take a value, by option name (a flag shows none).
PLACEHOLDERS = {
    "--out": "DIR", "--scenario": "NAME|FILE.toml", "--param": "NAME=VALUE", "--fault": "NAME=LEVEL",
    "--params-file": "FILE.toml", "--duration": "TIME", "--method": "METHOD", "--rate": "HZ", "--rtol": "TOL",
    "--step": "TIME", "--params": "NAME,...", "--holdout": "RUN,...", "--config": "FILE.toml",
    "--requirements": "FILE.toml", "--document": "FILE.toml", "--scheduler": "tcp://HOST:PORT",
    "--workers": "N", "--threads": "N", "--seed": "N", "--actuators": "N", "--flight-hours": "FH",
    "--unit": "SEED|FILE.toml", "--pressures": "PCT,...", "--loads": "PCT,...", "--leakages": "FLOW,... UNIT",
    "--leakage-load": "PCT", "--leakage-pressures": "PCT,...", "--response": "NAME", "--alpha": "A",
    "--beta": "B", "--lam": "L", "--particles": "N", "--trajectories": "N", "--forgetting": "F",
    "--growth": "constant|time|state", "--resampling": "NAME", "--feature": "COLUMN", "--date": "YYYY-MM-DD",
    "--doc-number": "TEXT", "--revision": "TEXT", "--title": "TEXT", "--programme": "TEXT", "--prepared": "NAME",
    "--checked": "NAME", "--approved": "NAME", "--part-number": "TEXT", "--serial-number": "TEXT",
}
