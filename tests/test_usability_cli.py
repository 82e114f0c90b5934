"""The CLI at the bench: the one progress reporter (ETA, plain lines when redirected), the fit's pass lines,
-q/-v after the subcommand, help with examples and placeholders, engineering units out of linearize."""

import io
import json
import math
import re

import pytest
import typer
from rich.console import Console

from workbench.cli import app, hoist_global_flags, main, polish
from workbench.cli.common import ProgressReporter, Verbosity
from workbench.cli.examples import EXAMPLES
from workbench.cli.fit import fit_progress


class FakeClock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


def _reporter(label="runs", total=4, interval=10.0):
    buffer = io.StringIO()
    clock = FakeClock()
    console = Console(file=buffer, width=200, force_terminal=False)
    reporter = ProgressReporter(label, total, interval=interval, terminal=False, clock=clock, console=console)
    return reporter, clock, buffer


@pytest.fixture(autouse=True)
def _normal_verbosity():
    Verbosity.level = 0
    yield
    Verbosity.level = 0


def test_redirected_progress_prints_plain_lines_with_an_eta_and_a_last_line():
    reporter, clock, buffer = _reporter()
    with reporter:
        clock.now = 10.0
        reporter.update(1, detail="run 1")  # first line at once
        clock.now = 15.0
        reporter.update(2, detail="run 2")  # within the interval: no line
        clock.now = 20.0
        reporter.update(2, detail="run 3")  # 2 of 4 in 20 s: 20 s to go
        clock.now = 41.0
        reporter.update(4, detail="run 4")
    assert buffer.getvalue().splitlines() == [
        "runs: 1/4 (25 %), 0:10 elapsed, ETA 0:30 - run 1",
        "runs: 2/4 (50 %), 0:20 elapsed, ETA 0:20 - run 3",
        "runs: 4/4 (100 %), 0:41 elapsed, ETA 0:00 - run 4",
        "runs: 4/4 (100 %), 0:41 elapsed, done - run 4",
    ]


def test_a_callers_eta_wins_and_quiet_prints_nothing():
    reporter, clock, buffer = _reporter(total=10)
    with reporter:
        clock.now = 5.0
        reporter.update(1, eta=3725.0)
    assert buffer.getvalue().splitlines()[0] == "runs: 1/10 (10 %), 0:05 elapsed, ETA 1:02:05"
    Verbosity.level = -1
    reporter, clock, buffer = _reporter()
    with reporter:
        reporter.update(1)
        reporter.message("a log line")
    assert buffer.getvalue() == ""


def test_sweep_progress_feeds_the_reporter():
    from workbench.sweep import SweepProgress

    reporter, clock, buffer = _reporter(label="fleet", total=None)
    with reporter:
        clock.now = 30.0
        reporter.sweep_callback()(SweepProgress(total=8, finished=3, done=2, skipped=1, failed=0, elapsed_s=30.0,
                                                eta_s=75.0))
    assert buffer.getvalue().splitlines()[0] == \
        "fleet: 3/8 (38 %), 0:30 elapsed, ETA 1:15 - 2 computed, 1 from an earlier run"


def test_the_fit_log_becomes_numbered_passes_with_the_cost_before_and_after():
    reporter, clock, buffer = _reporter(label="fit", total=None, interval=1e9)
    with reporter:
        on_line = fit_progress(reporter)
        on_line("fit plan: 2 stages, up to 3 passes on 4 runs")
        on_line("pass: closed-loop, 6 parameters on 1 s windows (fixed), cost 1.5e+05 → 2.1e+03 in 7 iterations "
                "(converged)")
        on_line("  estimates, in production tolerances from nominal: a=+0.10")
        on_line("warning: something")
    lines = buffer.getvalue().splitlines()
    assert lines[:2] == ["fit: 0/3 (0 %), 0:00 elapsed - starting", "fit plan: 2 stages, up to 3 passes on 4 runs"]
    assert "pass 1/3: closed-loop, 6 parameters on 1 s windows (fixed), cost 1.5e+05 → 2.1e+03 in 7 iterations " \
        "(converged)" in lines
    assert "warning: something" in lines
    assert not any("estimates, in production tolerances" in line for line in lines)  # only with -v
    assert reporter.done == 1 and reporter.total == 3


def test_global_flags_after_the_subcommand_are_moved_before_it():
    assert hoist_global_flags(["simulate", "--out", "x", "-q"]) == ["-q", "simulate", "--out", "x"]
    assert hoist_global_flags(["bench", "inspect", "-vv", "f", "--", "-q"]) == ["-vv", "bench", "inspect", "f",
                                                                                "--", "-q"]


def test_quiet_after_the_subcommand_hides_the_status_lines(capsys):
    from pathlib import Path

    runs = Path(__file__).resolve().parents[1] / "bench_data" / "samples" / "runs"
    files = [str(runs / "step_sidecar.csv"), str(runs / "step_sidecar.toml")]
    assert main(["bench", "inspect", *files]) == 0
    assert "skipped" in capsys.readouterr().err
    assert main(["bench", "inspect", *files, "-q"]) == 0
    assert "skipped" not in capsys.readouterr().err


def _leaves(group, path=""):
    for name, sub in getattr(group, "commands", {}).items():
        full = f"{path} {name}".strip()
        if getattr(sub, "commands", None):
            yield from _leaves(sub, full)
        else:
            yield full, sub


def test_every_command_has_examples_and_its_help_shows_them_with_placeholders(capsys):
    root = polish(typer.main.get_command(app))
    leaves = dict(_leaves(root))
    assert set(leaves) == set(EXAMPLES), "every command has examples, and every example a command"
    for path in leaves:
        assert main([*path.split(), "--help"]) == 0
        shown = re.sub(r"\s+", " ", re.sub(r"[│╭╮╰╯─]", " ", capsys.readouterr().out))
        assert "Examples (from the repository root):" in shown, path
        for example in EXAMPLES[path]:
            assert example.line.split(" --")[0] in shown, (path, example.line)
        assert "<bool>" not in shown and "<list[str]>" not in shown, path
        assert example.line.startswith(f"workbench {path}")


def test_bench_help_names_its_commands(capsys):
    assert main(["bench", "--help"]) == 0
    shown = capsys.readouterr().out
    for command in ("channels", "inspect", "convert", "generate"):
        assert re.search(rf"│ {command}\s", shown), command
    assert "validate," not in shown


ENGINEERING_UNITS = {"bar/mm", "(L/min)/mm", "(L/min)/bar", "Hz", "1", "dB", "deg", "um/bar", "mm/mA", "kN/mm",
                     "um", "kN", "bar", "(bar/mm)/(L/min)"}


def test_linearize_prints_engineering_units_and_one_frequency_unit(tmp_path, capsys):
    out = tmp_path / "lin"
    at = "ps=345 bar, load=30 %, x=0 mm, leak=3.03 L/min"
    assert main(["linearize", "--at", at, "--sweep", "leak=0:6 L/min:2", "--out", str(out), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    si = json.loads((out / "summary.json").read_text())
    figures = printed["figures"]
    assert {f["unit"] for f in figures.values()} <= ENGINEERING_UNITS
    assert figures["Kp"]["value"] == pytest.approx(si["Kp"] * 1e-8, rel=1e-12)  # Pa/m -> bar/mm
    assert figures["Kc"]["value"] == pytest.approx(si["Kc"] * 6e4 * 1e5, rel=1e-12)  # m^3/(s Pa) -> (L/min)/bar
    assert figures["f_h"]["value"] == pytest.approx(si["omega_h"] / (2 * math.pi), rel=1e-12)
    assert figures["seal_gap"]["value"] == pytest.approx(si["seal_gap"] * 1e6, rel=1e-12)
    assert printed["leakage"]["text"] == "leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C"
    sweep = printed["sweep"]
    assert sweep["unit"] == "L/min at 270 bar"  # a leakage table names its reference pressure
    assert [p["value"] for p in sweep["points"]] == pytest.approx([0.0, 6.0])
    assert sweep["points"][1]["Kp_system"] == pytest.approx(si["sweep"][1]["Kp_system"] * 1e-8, rel=1e-12)
    assert "rad/s" not in json.dumps(printed)
    from workbench.cli.linearize import _render

    _render(printed)  # the terminal table of the same result
    text = capsys.readouterr().out
    assert "rad/s" not in text and "Pa/m" not in text
    assert re.search(r"Kp_system\s+│ [0-9.e+]+ bar/mm", text)
    assert re.search(r"f_h\s+│ [0-9.]+ Hz", text)
    assert "sweep of leakage [L/min at 270 bar]:" in text


def test_fit_parameters_are_printed_in_their_engineering_units():
    from workbench.cli.fit import engineering_parameters

    records = [{"name": "h_leak", "unit": "m", "identifiable": True, "nominal": 7.2e-6, "estimate": 2.34e-5,
                "ci95_low": 2.3e-5, "ci95_high": 2.4e-5, "std": 1e-7, "sigma": 5e-7, "tolerance_low": 5e-6,
                "tolerance_high": 9e-6},
               {"name": "valve_discharge_coefficient", "unit": "dimensionless", "estimate": 0.6}]
    h, cd = engineering_parameters(records)
    assert h["unit"] == "um" and h["si_unit"] == "m"
    assert h["estimate"] == pytest.approx(23.4, rel=1e-12) and h["ci95_high"] == pytest.approx(24.0, rel=1e-12)
    assert h["std"] == pytest.approx(0.1, rel=1e-9) and h["sigma"] == pytest.approx(0.5, rel=1e-9)
    assert cd == records[1]
    assert records[0]["unit"] == "m"  # the summary's own records are left alone


def test_doe_responses_are_printed_in_engineering_units():
    from workbench.cli.doe import engineering_responses

    result = {"name": "grid", "responses": {
        "leak_270bar": {"unit": "m^3/s", "finite": 2, "min": 0.0, "mean": 2.5e-5, "max": 5.05e-5},
        "f_HALeak": {"unit": "m/Pa", "finite": 2, "min": 1e-12, "mean": 2e-12, "max": 3e-12}}}
    shown = engineering_responses(result)["responses"]
    assert shown["leak_270bar"]["unit"] == "L/min at 270 bar"
    assert shown["leak_270bar"]["max"] == pytest.approx(3.03, rel=1e-12)
    assert shown["f_HALeak"]["unit"] == "um/bar" and shown["f_HALeak"]["mean"] == pytest.approx(0.2, rel=1e-12)
    assert result["responses"]["f_HALeak"]["unit"] == "m/Pa"  # the summary itself is left in SI


def test_the_heartbeat_prints_between_updates_with_the_callers_eta_counted_down():
    import time

    buffer = io.StringIO()
    console = Console(file=buffer, width=200, force_terminal=False)
    with ProgressReporter("demo", 8, interval=0.05, terminal=False, console=console, heartbeat=True) as reporter:
        reporter.update(1, 8, "stage 2/8 fit", eta=100.0, now=True)
        time.sleep(0.5)  # no update meanwhile: the heartbeat speaks
    lines = buffer.getvalue().splitlines()
    assert len(lines) >= 3 and lines[-1].endswith("done - stage 2/8 fit")
    found = map(re.compile(r"ETA (\d+):(\d\d)").search, lines)
    etas = [int(m.group(1)) * 60 + int(m.group(2)) for m in found if m]
    assert etas[0] == 100 and all(a >= b for a, b in zip(etas, etas[1:], strict=False)) and len(etas) >= 2
    # without the heartbeat, nothing between updates
    buffer = io.StringIO()
    console = Console(file=buffer, width=200, force_terminal=False)
    with ProgressReporter("demo", 8, interval=0.05, terminal=False, console=console) as reporter:
        reporter.update(1, 8, "stage 2/8 fit", eta=100.0)
        time.sleep(0.3)
    assert len(buffer.getvalue().splitlines()) == 2
