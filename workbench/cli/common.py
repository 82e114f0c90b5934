"""What every command shares: the consoles, the verbosity, and printing a result as text or JSON.

Commands print their results to stdout (as JSON with `--json`) and progress and diagnostics to stderr, so a
script can pipe `workbench ... --json` straight into `jq`.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from typing import Annotated, Any

import typer
from rich.console import Console

stdout = Console(soft_wrap=True)
stderr = Console(stderr=True, soft_wrap=True)


class Verbosity:
    """Global -v/-q level: 0 normal, >0 more detail, <0 quiet (no progress bars)."""

    level = 0


JSON_OPTION = typer.Option(False, "--json", help="Print the result as JSON on stdout.")
OverwriteOption = Annotated[bool, typer.Option(
    "--overwrite", help="Replace an earlier result folder of the workbench at --out (nothing else is replaced)."
)]


def info(message: str) -> None:
    """A progress or status line on stderr, hidden by -q."""
    if Verbosity.level >= 0:
        stderr.print(message)


def debug(message: str) -> None:
    """A detail line on stderr, shown with -v."""
    if Verbosity.level > 0:
        stderr.print(f"[dim]{message}[/dim]")


def emit(result: Any, as_json: bool, render: Callable[[Any], None]) -> None:
    """Print `result` as JSON, or through `render` as rich text."""
    if as_json:
        from bench_data.results import to_jsonable

        typer.echo(json.dumps(to_jsonable(result), indent=2, sort_keys=True))
    else:
        render(result)


def progress():
    """A rich progress bar on stderr (disabled with -q)."""
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

    return Progress(
        TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(),
        console=stderr, disable=Verbosity.level < 0, transient=False,
    )


#: Python arguments of the library functions that a command exposes as flags of another spelling; any other
#: argument in `FLAG_ARGUMENTS` is the flag `--name-with-dashes`. The one place where arguments become flags.
FLAG_SPELLING = {"params_file": "--params-file", "channel_map": "--channel-map", "n_particles": "--particles",
                 "n_trajectories": "--trajectories"}
FLAG_ARGUMENTS = frozenset({
    "resample", "unit", "pressures", "leakage_pressures", "loads", "leakage_load", "leakages", "duration",
    "workers", "threads", "sweep", "scenario", "rate", "method", "rtol", "step", "holdout", "params", "at", "seed",
    "config", "units", "mat_version", "params_file", "channel_map", "requirements", "scheduler", "actuators",
    "flight_hours", "alpha", "beta", "lam", "forgetting", "growth", "resampling", "feature", "n_particles",
    "n_trajectories", "undetermined_value", "parameters", "criterion", "restarts",
})


def flag_for(where: str) -> str:
    """The flag of a library argument name (`leakage_load` -> `--leakage-load`); anything else unchanged."""
    if where in FLAG_SPELLING:
        return FLAG_SPELLING[where]
    return f"--{where.replace('_', '-')}" if where in FLAG_ARGUMENTS else where


def error_line(err: Exception) -> str:
    """The one stderr line of a workbench error, with a library argument named by its flag."""
    from bench_data.errors import BadInputError

    if isinstance(err, BadInputError):
        return f"{flag_for(err.where)}: {err.what}"
    return str(err)


def _clock(seconds: float) -> str:
    """`83.2` -> `1:23`, `3725` -> `1:02:05`."""
    s = max(0, int(round(seconds)))
    h, rest = divmod(s, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class ProgressReporter:
    """The one progress display of the CLI, fed by the progress callbacks of the public functions.

    On a terminal it is a rich bar with done/total, elapsed time and ETA; with stderr redirected (a log file, a
    pipe, CI) it prints a plain line when at least `interval` seconds passed since the last one, and at the end:
    `fit: 3/12 (25 %), 0:41 elapsed, ETA 2:03 - pass 2/3`. Nothing with -q. Use as a context manager and call
    `update(done, total, detail)`; the ETA is the elapsed time scaled by the fraction still to do.

    Parameters
    ----------
    label
        What is progressing ("campaign", "fit", "fleet").
    total
        Number of steps, if known (an `update` may change it).
    interval
        Seconds between plain lines when stderr is not a terminal.
    terminal
        Force the bar (True) or the plain lines (False); None asks stderr.
    clock
        The time source (seconds), `time.monotonic` by default.
    heartbeat
        With stderr redirected, also print the line every `interval` seconds between updates (a stage that
        reports only at its start and end is not silent), the caller's ETA counted down meanwhile.
    """

    def __init__(self, label: str, total: int | None = None, *, interval: float = 10.0,
                 terminal: bool | None = None, clock: Callable[[], float] | None = None,
                 console: Console | None = None, heartbeat: bool = False) -> None:
        import threading
        import time

        self.label = label
        self.total = total
        self.interval = interval
        self.console = console or stderr
        self.terminal = self.console.is_terminal if terminal is None else terminal
        self.clock = clock or time.monotonic
        self.done = 0
        self.detail = ""
        self._start = self.clock()
        self._last_line = -float("inf")
        self._bar = None
        self._task = None
        self._eta: float | None = None
        self._eta_at = 0.0
        self.heartbeat = heartbeat
        self._stop = threading.Event()
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None

    def _beat(self) -> None:
        """The heartbeat thread: the plain line whenever `interval` seconds passed without one."""
        while not self._stop.wait(min(1.0, self.interval)):
            with self._lock:
                if self.clock() - self._last_line >= self.interval:
                    self._last_line = self.clock()
                    self.console.print(self.line(), highlight=False)

    def __enter__(self) -> ProgressReporter:
        self._start = self.clock()
        if self.heartbeat and not self.terminal and Verbosity.level >= 0:
            import threading

            self._thread = threading.Thread(target=self._beat, name=f"progress {self.label}", daemon=True)
            self._thread.start()
        if Verbosity.level >= 0 and self.terminal:
            from rich.progress import (
                BarColumn,
                MofNCompleteColumn,
                Progress,
                ProgressColumn,
                TextColumn,
                TimeElapsedColumn,
            )
            from rich.text import Text

            reporter = self

            class EtaColumn(ProgressColumn):
                """The reporter's own ETA (the caller's, counted down), the same as its plain lines."""

                def render(self, task: Any) -> Text:
                    eta = reporter.eta()
                    return Text("ETA " + ("-:--" if eta is None else _clock(eta)), style="progress.remaining")

            self._bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                                 TimeElapsedColumn(), EtaColumn(), console=self.console, transient=False)
            self._bar.__enter__()
            self._task = self._bar.add_task(self.label, total=self.total)
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
        if self._bar is not None:
            self._bar.__exit__(*exc)
        elif exc[0] is None and Verbosity.level >= 0 and self.done:
            self.console.print(self.line(final=True), highlight=False)

    def eta(self) -> float | None:
        """Seconds still to go: the caller's estimate if it gave one, else from the mean time per finished step;
        None before the first step."""
        if self._eta is not None:
            return max(self._eta - (self.clock() - self._eta_at), 0.0)
        if not self.total or not self.done:
            return None
        elapsed = self.clock() - self._start
        return elapsed * (self.total - self.done) / self.done

    def line(self, final: bool = False) -> str:
        """The plain progress line."""
        elapsed = _clock(self.clock() - self._start)
        if self.total:
            share = 100 * self.done / self.total
            head = f"{self.label}: {self.done}/{self.total} ({share:.0f} %), {elapsed} elapsed"
        else:
            head = f"{self.label}: {self.done} done, {elapsed} elapsed"
        eta = self.eta()
        tail = ", done" if final else (f", ETA {_clock(eta)}" if eta is not None else "")
        return f"{head}{tail}" + (f" - {self.detail}" if self.detail else "")

    def update(self, done: int, total: int | None = None, detail: str = "", eta: float | None = None,
               *, now: bool = False) -> None:
        """Record progress: `done` steps of `total` finished, `detail` what is running now, `eta` the caller's
        estimate of the seconds to go (None: the reporter's own); `now` prints the plain line at once (a new
        stage), whatever the interval."""
        self._eta = eta
        self._eta_at = self.clock()
        self.done = int(done)
        if total is not None:
            self.total = int(total)
        self.detail = detail
        if Verbosity.level < 0:
            return
        if self._bar is not None:
            description = f"{self.label}: {detail}" if detail else self.label
            self._bar.update(self._task, completed=self.done, total=self.total, description=description)
            return
        with self._lock:
            t = self.clock()
            if now or t - self._last_line >= self.interval:
                self._last_line = t
                self.console.print(self.line(), highlight=False)

    def sweep_callback(self) -> Callable[[Any], None]:
        """A progress callback for `workbench.sweep.run_sweep` (fleet, DOE): its `SweepProgress` to `update`."""

        def on_progress(p: Any) -> None:
            failed = f", {p.failed} failed" if p.failed else ""
            skipped = f", {p.skipped} from an earlier run" if p.skipped else ""
            self.update(p.finished, p.total, f"{p.done} computed{skipped}{failed}", eta=p.eta_s)

        return on_progress

    def message(self, text: str) -> None:
        """A log line of the running stage, above the bar (or as a plain line); hidden by -q."""
        if Verbosity.level < 0:
            return
        if self._bar is not None:
            self._bar.console.print(text, highlight=False)
        else:
            self.console.print(text, highlight=False)
