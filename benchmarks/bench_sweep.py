"""Benchmark: the sweep engine (`workbench.sweep`) on 2 workers against a serial loop, its overhead per point
and the driver's memory over 5,000 points.

1. Real-model throughput: a 32-point bench grid (supply 85-100 % x load 0/30 % x leakage 0-3 L/min, the
   10 s leak-check scenario, f_HALeak) run by a serial loop in this process and by `run_sweep` on a
   `LocalCluster` of 2 worker processes. Points per minute end to end (the serial loop's one model build; the
   cluster's start and each worker's model build) and in the steady state (from the 3rd finished point on).
   Target: >= 1.8x on 2 workers.
2. Scheduling overhead: 1,000 points of a task that returns at once, on the same 2 workers and inline (the
   store's write alone).
3. Memory: the driver's resident set size (psutil) every 500 points of a 5,000-point sweep of a cheap response.

`python -m benchmarks.run sweep` updates RESULTS.md; `python -m benchmarks.bench_sweep` prints the section.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

TARGET_SPEEDUP = 1.8
WORKERS = 2
N_CHEAP = 1000
N_MEMORY = 5000


def cheap(i: int) -> dict:
    """A response that costs nothing: what is left is the engine's own cost."""
    return {"y": float(i) * 0.5}


def _grid_points() -> list[dict]:
    from workbench.doe import designs, make_factor, make_sweep

    factors = [make_factor("supply", unit="%", levels=[85, 90, 95, 100]),
               make_factor("load", unit="%", levels=[0, 30]),
               make_factor("leakage", unit="L/min", levels=[0, 1, 2, 3])]
    sweep = make_sweep(designs.full_factorial(factors), ["f_HALeak"], scenario="leak-check", duration_s=10.0)
    return sweep.points()


def _steady_rate(times: list[float]) -> float:
    """Points per minute from the 3rd completion to the last."""
    if len(times) < 4:
        return float("nan")
    return (len(times) - 3) / (times[-1] - times[2]) * 60.0


def _real_model(tmp: Path) -> dict:
    from threadpoolctl import threadpool_limits

    from workbench.doe.responses import evaluate_point
    from workbench.sweep import run_sweep

    points = _grid_points()
    n = len(points)
    t0 = time.perf_counter()
    serial_times = []
    serial_values = []
    c0 = time.process_time()
    for p in points:
        serial_values.append(evaluate_point(**p)["f_HALeak"])
        serial_times.append(time.perf_counter() - t0)
        if len(serial_times) == 1:
            c0 = time.process_time()  # CPU per point without the model build
    serial_cpu = (time.process_time() - c0) / (n - 1)
    serial_wall = serial_times[-1]
    # The same loop with BLAS/OpenMP held to one thread, as in each dask worker (the nanny sets
    # OMP_NUM_THREADS=1): the loop above already spreads part of each point over both cores.
    one_times = []
    with threadpool_limits(1):
        t0 = time.perf_counter()
        for p in points:
            evaluate_point(**p)
            one_times.append(time.perf_counter() - t0)
    par_times: list[float] = []
    t0 = time.perf_counter()
    res = run_sweep(evaluate_point, points, tmp / "real", workers=WORKERS,
                    progress=lambda p: par_times.append(time.perf_counter() - t0))
    par_wall = time.perf_counter() - t0
    same = all(o.value["f_HALeak"] == v for o, v in zip(res, serial_values, strict=True))
    from workbench.sweep import read_store

    cpus = sorted(r["cpu_s"] for r in read_store(tmp / "real"))[:-WORKERS]  # without each worker's model build
    worker_cpu = sum(cpus) / len(cpus)
    return {"n": n, "serial_wall": serial_wall, "par_wall": par_wall, "serial_steady": _steady_rate(serial_times),
            "one_wall": one_times[-1], "one_steady": _steady_rate(one_times), "serial_cpu": serial_cpu,
            "worker_cpu": worker_cpu,
            "par_steady": _steady_rate(par_times), "first_serial": serial_times[0], "first_par": par_times[0],
            "failed": res.failed, "same": same}


def _overhead(tmp: Path) -> dict:
    from workbench.sweep import run_sweep

    points = [{"i": i} for i in range(N_CHEAP)]
    t0 = time.perf_counter()
    run_sweep(cheap, points, tmp / "inline", scheduler="inline", progress=False)
    inline = time.perf_counter() - t0
    times: list[float] = []
    t0, c0 = time.perf_counter(), time.process_time()
    run_sweep(cheap, points, tmp / "dask", workers=WORKERS, progress=lambda p: times.append(time.perf_counter()))
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    steady = (times[-1] - times[99]) / (len(times) - 100)
    return {"inline_per_point": inline / N_CHEAP, "dask_wall": wall, "dask_per_point": steady,
            "driver_cpu_per_point": cpu / N_CHEAP}


def _memory(tmp: Path) -> list[tuple[int, float]]:
    import psutil

    from workbench.sweep import run_sweep

    proc = psutil.Process()
    samples: list[tuple[int, float]] = []

    def progress(p) -> None:
        if p.finished % 500 == 0:
            samples.append((p.finished, proc.memory_info().rss / 2**20))

    run_sweep(cheap, [{"i": i} for i in range(N_MEMORY)], tmp / "memory", workers=WORKERS, progress=progress)
    return samples


def run() -> str:
    load = os.getloadavg()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        real = _real_model(tmp)
        over = _overhead(tmp)
        mem = _memory(tmp)
    load_end = os.getloadavg()
    e2e = real["serial_wall"] / real["par_wall"]
    steady = real["par_steady"] / real["serial_steady"]
    steady_one = real["par_steady"] / real["one_steady"]
    verdict = "meets" if steady >= TARGET_SPEEDUP else "misses"
    ppm_serial, ppm_par = real["n"] / real["serial_wall"] * 60, real["n"] / real["par_wall"] * 60
    mem_rows = "\n".join(f"| {k} | {rss:.1f} |" for k, rss in mem)
    growth = mem[-1][1] - mem[1][1] if len(mem) > 1 else float("nan")
    return f"""## Sweep engine (`workbench.sweep` on dask.distributed)

Load average when it started: {load[0]:.1f} / {load[1]:.1f} / {load[2]:.1f} (1/5/15 min), at the end
{load_end[0]:.1f}: the machine's 2 cores are shared, so every rate below is a lower bound of an idle machine's.

**Real model, {real['n']} points** (bench grid, 10 s leak-check scenario, f_HALeak; values identical to the serial
loop's: {real['same']}; failed: {real['failed']}):

| | serial loop | `run_sweep`, LocalCluster of {WORKERS} workers | ratio |
|---|---|---|---|
| wall time, end to end | {real['serial_wall']:.1f} s | {real['par_wall']:.1f} s | {e2e:.2f}x |
| points per minute, end to end | {ppm_serial:.0f} | {ppm_par:.0f} | {e2e:.2f}x |
| points per minute, steady state (3rd point on) | {real['serial_steady']:.0f} | {real['par_steady']:.0f} \
| {steady:.2f}x |
| first point done after | {real['first_serial']:.1f} s (model build) | {real['first_par']:.1f} s \
(cluster + builds) | |
| serial loop held to 1 BLAS/OpenMP thread: points per minute, steady | {real['one_steady']:.0f} \
| {real['par_steady']:.0f} | {steady_one:.2f}x |

CPU time per point (model build left out): {real['serial_cpu'] * 1e3:.0f} ms in the serial loop,
{real['worker_cpu'] * 1e3:.0f} ms inside a worker. On an idle 2-core machine two workers would then run
{WORKERS * real['serial_cpu'] / real['worker_cpu']:.2f}x the serial loop's points per minute, less the driver's
share (below): an estimate from CPU times, not a measurement. This machine runs the Linux autogroup scheduler
(`/proc/sys/kernel/sched_autogroup_enabled` = 1) and was shared: CPU is divided between sessions, so the
benchmark's workers split its one session's share instead of adding a core each, and the wall-clock ratios above
measure that as much as the engine.

Steady-state speed-up over the plain serial loop {steady:.2f}x: {verdict} the {TARGET_SPEEDUP}x target
({steady_one:.2f}x over the one-thread loop, the parallel efficiency of the 2 workers). End to end the cluster's
start and the two workers' model builds weigh on a sweep this short.

**Scheduling overhead** ({N_CHEAP} points of a task that returns at once): {over['dask_per_point'] * 1e3:.2f} ms
per point on {WORKERS} workers in the steady state ({over['dask_wall']:.1f} s in all, cluster start included);
the driver process (client, scheduler, store) spent {over['driver_cpu_per_point'] * 1e3:.2f} ms of CPU per point
(cluster start included), the figure that does not depend on the machine's load; the store's atomic write
alone (inline) {over['inline_per_point'] * 1e3:.2f} ms per point.

**Driver memory over {N_MEMORY} points** of the cheap task (resident set size, MiB):

| points finished | RSS (MiB) |
|---|---|
{mem_rows}

Growth from 1,000 to {N_MEMORY} points: {growth:+.1f} MiB.
"""


if __name__ == "__main__":
    print(run())
