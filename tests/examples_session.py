"""The one session of every help example and README line (tests/test_usability_examples.py), run once per test
session (the `examples_session` fixture of tests/conftest.py): its quick demo also serves tests/test_demo.py,
which would otherwise run the same demo a second time (~190 CPU s)."""

from __future__ import annotations

import contextlib
import io
import os
import re
import resource
import shlex
import time
from pathlib import Path

from workbench.cli import main
from workbench.cli.examples import EXAMPLES, README_SHORT

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```sh\n(.*?)```", README, flags=re.S)
DEMO_LINE = "workbench demo --quick --out out/demo-quick"


def _words(line: str) -> list[str]:
    return shlex.split(line, comments=True)


def readme_session() -> list[str]:
    block = next(b for b in BLOCKS if "workbench bench" in b)
    joined = re.sub(r"\\\n\s*", " ", block)
    return [shlex.join(_words(line)) for line in joined.splitlines() if _words(line)]


def _cpu() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run_session(folder: Path) -> tuple[Path, dict, dict]:
    """Run every tested line once in the scratch folder `folder`: (folder, {line: (exit code, stderr, CPU s,
    wall s)}, {"demo": (DemoResult, progress events)} of the demo line's real `run_demo` call)."""
    import workbench.demo

    real_run_demo, captured = workbench.demo.run_demo, {}

    def recording_run_demo(out, **kwargs):  # the real function; its result and events are kept for test_demo
        events, shown = [], kwargs.get("progress")
        kwargs["progress"] = lambda e: (events.append(e), shown and shown(e))
        result = real_run_demo(out, **kwargs)
        captured["demo"] = (result, events)
        return result

    lines = [ex.tested for examples in EXAMPLES.values() for ex in examples]
    lines += [README_SHORT.get(line, line) for line in readme_session()]
    ran: dict[str, tuple[int, str, float, float]] = {}
    cwd = os.getcwd()
    os.chdir(folder)
    workbench.demo.run_demo = recording_run_demo
    try:
        for line in lines:
            key = shlex.join(_words(line))
            if key in ran:
                continue
            err = io.StringIO()
            cpu, wall = _cpu(), time.perf_counter()
            with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
                rc = main(_words(line)[1:])
            ran[key] = (rc, err.getvalue(), _cpu() - cpu, time.perf_counter() - wall)
    finally:
        workbench.demo.run_demo = real_run_demo
        os.chdir(cwd)
    print("\nCPU s  wall s  line")
    for key, (_, _, cpu, wall) in sorted(ran.items(), key=lambda kv: -kv[1][2]):
        print(f"{cpu:6.1f} {wall:7.1f}  {key}")
    print(f"{sum(v[2] for v in ran.values()):6.1f} {sum(v[3] for v in ran.values()):7.1f}  in all")
    return folder, ran, captured


