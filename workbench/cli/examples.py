"""The examples of every command's `--help`, the one list: shown in the help (`polish`) and run, as written,
from the repository root by `tests/test_usability_examples.py`, in list order, together with the README's bench
session (`README_SHORT`).

Each command path ("bench inspect") maps to examples: (command line, what it does, slow, short). The lines use
only files the repository ships or that an earlier example of the list wrote (under `out/`). An example that
takes minutes carries a `short` line: the same command with the same flags and `--out`, on smaller inputs
(fewer parameters, runs, supplies or loads, a shorter duration); the test suite runs that one instead, and
checks that it differs from the line only there. Everything else runs exactly as written.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Example:
    """One help example: the command line as typed, what it shows, whether it takes more than ~20 s, and the
    shorter line the test suite runs in its place (None: the line itself)."""

    line: str
    what: str
    slow: bool = False
    short: str | None = None

    @property
    def tested(self) -> str:
        """The line the test suite runs."""
        return self.short or self.line


REF = "bench_data/reference"
RUN = f"{REF}/run_10_s100_l30_q0p00.parquet"
SAMPLES = "bench_data/samples"
FIT = f"workbench fit {RUN} --params magnet_flux --out out/fit"
CAMPAIGN = ('workbench bench generate --unit 7 --pressures 100 --loads 30 --leakages "0,3 L/min" --duration 8s '
            "--out out/campaign")
DEMO_QUICK = "workbench demo --quick --out out/demo-quick"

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
        Example(CAMPAIGN, "a small campaign of unit 7 on the virtual bench (2 runs, a result folder)"),
    ),
    "simulate": (
        Example('workbench simulate --scenario step --duration 0.5s --fault leakage="3.03 L/min @ 270 bar" '
                "--out out/sim-step", "a step with a leaky seal given as a flow at 270 bar"),
        Example('workbench simulate --scenario sine --duration 1s --fault leakage="23.4 um" --signals all '
                "--out out/sim-sine", "the same leakage as a seal gap; every internal signal written"),
    ),
    "fit": (
        Example(FIT, "one run, one parameter (seconds on a quiet machine, a minute when it is busy); the whole "
                f"reference campaign: workbench fit {REF} --holdout run_13_s100_l30_q2p00 --out out/fit-all "
                "(about 40 s on a quiet machine)", slow=True),
    ),
    "linearize": (
        Example('workbench linearize --params-file out/fit/calibrated.toml --at "ps=345 bar, load=30 %, x=0 mm, '
                'leak=0 L/min" --sweep "leak=0:6 L/min:13" --out out/lin',
                "the calibrated unit's pressure gain, hydraulic mode and margins along a leakage sweep"),
        Example('workbench linearize --at "ps=3000 psi, load=30 %, x=0 mm, leak=0.8 gal/min" --out out/lin-psi',
                "one operating point in US units: echoed in psi and gal/min, bar and L/min next to them"),
    ),
    "report": (
        Example("workbench report out/inspect out/fit out/lin --out out/report.pdf "
                "--requirements reports/requirements_default.toml",
                "a PDF report of the inspection, the calibration and the linear analysis"),
    ),
    "export-fmu": (
        Example("workbench export-fmu --params-file out/fit/calibrated.toml --out out/unit.fmu",
                "the calibrated unit as an FMI 3.0 FMU, checked by FMPy (needs a C compiler and FMPy)"),
    ),
    "design-test": (
        Example("workbench design-test --parameters magnet_flux,feedback_spring_stiffness --out out/design",
                "a D-optimal bench sequence as long as the seed's standard one, written as a campaign file "
                "(minutes)", slow=True,
                short="workbench design-test --parameters magnet_flux --pressures 100 --loads 30 --duration 8s "
                      "--out out/design"),
    ),
    "doe run": (
        Example("workbench doe run examples/tolerance_scatter.toml --out out/scatter",
                "the 32-point production-tolerance scatter of the pressure gain and the leakage (no simulation)"),
        Example("workbench doe run examples/bench_grid.toml --out out/bench_grid --workers 2",
                "the seed's 48-point bench grid of simulations (a few minutes on 2 cores)", slow=True,
                short="workbench doe run tests/data/bench_grid_short.toml --out out/bench_grid --workers 2"),
    ),
    "doe status": (
        Example("workbench doe status out/bench_grid", "how far the sweep got"),
    ),
    "doe analyze": (
        Example("workbench doe analyze out/bench_grid", "main effects and interactions"),
    ),
    "demo": (
        Example(DEMO_QUICK, "the whole chain on a subset and a 3-actuator fleet (a few minutes on 2 cores)",
                slow=True),
        Example("workbench demo", "the whole chain on the reference campaign and the default fleet (the fleet "
                "alone takes several minutes on 2 cores)", slow=True, short=DEMO_QUICK),
    ),
    "phm fleet": (
        Example("workbench phm fleet --quick --out out/fleet",
                "a reduced fleet (phm/fleet_quick.toml, 12 FH: too short to diagnose): its tables in a minute; "
                "the demo's quick fleet, worn out in ~20 flights: --config phm/fleet_demo_quick.toml (minutes)",
                slow=True),
    ),
    "phm diagnose": (
        Example("workbench phm diagnose out/demo-quick/fleet --config examples/diagnose_quick.toml "
                "--out out/diagnosis", "detection and classification on the demo's quick fleet"),
    ),
    "phm prognose": (
        Example("workbench phm prognose out/diagnosis --particles 1000 --out out/prognosis",
                "RUL predictions and their scores"),
    ),
}

#: The README's bench-session lines that take minutes, and the help example the test suite runs in their place
#: (the same command on smaller inputs); every other README line is a help example or runs as written.
README_SHORT = {
    "workbench bench generate --unit 7 --out out/campaign": CAMPAIGN,
    f"workbench fit {REF} --holdout run_13_s100_l30_q2p00 --out out/fit": FIT,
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
