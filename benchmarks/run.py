"""Run the benchmarks and update `benchmarks/RESULTS.md`.

    python -m benchmarks.run                   # every benchmarks/bench_*.py
    python -m benchmarks.run cli_startup ...   # only these (with or without the bench_ prefix)

Each `bench_<name>.py` has `run() -> str` returning a Markdown section. RESULTS.md begins with the machine, the
date and the command of the latest run; each section is kept between markers with the date and command that
produced it, so a run replaces only the sections it ran and keeps the others.
"""

from __future__ import annotations

import datetime as dt
import importlib
import os
import platform
import re
import sys
import traceback
from importlib import metadata
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "RESULTS.md"
PACKAGES = (
    "numpy", "scipy", "casadi", "cvxpy", "osqp", "clarabel", "scikit-learn", "pyarrow", "pandas", "h5py", "npTDMS",
    "asammdf", "pint", "typer", "rich", "dask", "typst", "scikit-sundae",
)
_SECTION = re.compile(r"<!-- begin (?P<name>\S+) -->\n(?P<body>.*?)<!-- end (?P=name) -->\n", re.S)


def discover() -> list[str]:
    """Names of the benchmark modules (`bench_cli_startup` for `benchmarks/bench_cli_startup.py`), sorted."""
    return sorted(p.stem for p in HERE.glob("bench_*.py"))


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _ram_gib() -> float:
    try:
        return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") / 2**30
    except (ValueError, OSError, AttributeError):
        return float("nan")


def machine() -> str:
    """A Markdown description of this machine and the software the numbers depend on."""
    usable = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    versions = []
    for name in PACKAGES:
        try:
            versions.append(f"{name} {metadata.version(name)}")
        except metadata.PackageNotFoundError:
            continue
    return "\n".join([
        f"- CPU: {_cpu_model()}, {os.cpu_count()} logical cores ({usable} usable by this process)",
        f"- RAM: {_ram_gib():.1f} GiB",
        f"- OS: {platform.platform()}",
        f"- Python: {platform.python_version()} ({platform.python_implementation()})",
        f"- Packages: {', '.join(versions)}",
    ])


def _resolve(names: list[str]) -> list[str]:
    known = discover()
    chosen = []
    for name in names:
        module = name if name.startswith("bench_") else f"bench_{name}"
        module = module.removesuffix(".py")
        if module not in known:
            raise SystemExit(f"error: no benchmark {name!r} (known: {', '.join(known)})")
        chosen.append(module)
    return chosen or known


def run_one(module: str) -> tuple[str, bool]:
    """The Markdown section of one benchmark, and whether it succeeded."""
    try:
        return importlib.import_module(f"benchmarks.{module}").run().rstrip() + "\n", True
    except Exception:  # a failed benchmark is reported in its section; the others still run
        return f"## {module}\n\nFAILED:\n\n```\n{traceback.format_exc()}```\n", False


def update(sections: dict[str, str], command: str, when: str, text: str = "") -> str:
    """RESULTS.md text with `sections` replaced (or added) and the others kept."""
    kept = {m["name"]: m["body"] for m in _SECTION.finditer(text)}
    for name, body in sections.items():
        kept[name] = f"_Run {when} by `{command}`._\n\n{body}"
    head = (
        "# Benchmark results\n\n"
        f"Latest run: {when}, `{command}`, on:\n\n{machine()}\n\n"
        "Each section says when and by which command it was measured; `python -m benchmarks.run NAME` reruns "
        "one.\n\n"
    )
    return head + "".join(f"<!-- begin {n} -->\n{kept[n]}<!-- end {n} -->\n\n" for n in sorted(kept))


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    modules = _resolve(args)
    command = " ".join(["python -m benchmarks.run", *args])
    when = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d %H:%M UTC")
    sections, ok = {}, True
    for module in modules:
        print(f"running {module} ...", file=sys.stderr, flush=True)
        sections[module], passed = run_one(module)
        ok &= passed
        print(sections[module])
    previous = RESULTS.read_text(encoding="utf-8") if RESULTS.exists() else ""
    tmp = RESULTS.with_suffix(".md.tmp")
    tmp.write_text(update(sections, command, when, previous), encoding="utf-8")
    os.replace(tmp, RESULTS)
    print(f"wrote {RESULTS}", file=sys.stderr)
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
