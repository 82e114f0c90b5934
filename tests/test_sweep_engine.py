"""The sweep engine (`workbench.sweep`): keys, the store, reruns, retries, crashed workers, a killed driver and
a real `dask scheduler` + `dask worker` cluster. Cheap tasks only (tests/sweep_tasks.py)."""

from __future__ import annotations

import hashlib
import io
import os
import signal
import socket
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pytest
from sweep_tasks import count_tasks, die_once, fail_on, flaky, not_a_mapping, square

from bench_data.errors import BadInputError
from workbench import __version__
from workbench.sweep import (
    IN_FLIGHT_PER_THREAD,
    ProgressPrinter,
    SweepProgress,
    canonical_json,
    point_key,
    read_store,
    run_sweep,
    store_path,
)

ROOT = Path(__file__).resolve().parents[1]
TESTS = Path(__file__).resolve().parent
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), str(TESTS)])}


@pytest.fixture(scope="module")
def cluster():
    """One LocalCluster of two worker processes shared by the tests that only need a cluster."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                      memory_limit=0) as c:
        yield c.scheduler_address


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie is dead for our purpose
    try:
        state = Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]
    except OSError:
        return False
    return state != "Z"


# --- keys ----------------------------------------------------------------------------------------------------


def test_key_is_sha256_of_the_canonical_json_hand_written():
    text = '{"point":{"a":1,"b":0.5,"name":"é"},"task":"mod:f","version":"9.9"}'
    assert point_key({"name": "é", "b": 0.5, "a": 1}, "mod:f", "9.9") == hashlib.sha256(text.encode()).hexdigest()
    assert canonical_json({"b": [1, 2.5], "a": None}) == '{"a":null,"b":[1,2.5]}'


def test_key_depends_on_values_task_and_version_not_on_order_or_numpy_types():
    k = point_key({"x": 1.0, "y": 2}, square, "0.1.0")
    assert k == point_key({"y": 2, "x": 1.0}, square, "0.1.0")
    assert k == point_key({"y": np.int64(2), "x": np.float64(1.0)}, square, "0.1.0")
    assert k != point_key({"x": 1.0, "y": 3}, square, "0.1.0")
    assert k != point_key({"x": 1.0, "y": 2}, square, "0.2.0")
    assert k != point_key({"x": 1.0, "y": 2}, fail_on, "0.1.0")
    assert point_key({"x": 1.0}, square) == point_key({"x": 1.0}, "sweep_tasks:square", __version__)


def test_points_that_are_not_json_are_refused(tmp_path):
    with pytest.raises(BadInputError, match=r"^point\.x: must be a finite number, got nan$"):
        point_key({"x": float("nan")}, square)
    with pytest.raises(BadInputError, match=r"^point\.x: is not JSON-serialisable \(ndarray\)$"):
        point_key({"x": np.zeros(2)}, square)
    with pytest.raises(BadInputError, match=r"^points\[1\]: must be a mapping of the point's inputs, got int$"):
        run_sweep(square, [{"x": 1.0}, 3], tmp_path, scheduler="inline", progress=False)
    with pytest.raises(BadInputError, match=r"^workers: must be a whole number >= 1, got 0$"):
        run_sweep(square, [{"x": 1.0}], tmp_path, workers=0, progress=False)
    with pytest.raises(BadInputError, match=r"^retries: must be a whole number >= 0, got -1$"):
        run_sweep(square, [{"x": 1.0}], tmp_path, retries=-1, progress=False)
    with pytest.raises(BadInputError, match=r"^scheduler: must be None, 'inline' or an address like "
                                            r"tcp://HOST:PORT, got 'localhost'$"):
        run_sweep(square, [{"x": 1.0}], tmp_path, scheduler="localhost", progress=False)
    (tmp_path / "file").write_text("x")
    with pytest.raises(BadInputError, match=r"file: exists and is not a folder$"):
        run_sweep(square, [{"x": 1.0}], tmp_path / "file", scheduler="inline", progress=False)
    assert list(tmp_path.iterdir()) == [tmp_path / "file"]  # nothing ran, nothing written


# --- the store, in this process -----------------------------------------------------------------------------


def test_inline_sweep_values_order_duplicates_and_store_files(tmp_path):
    points = [{"x": 3.0}, {"x": 1.0}, {"x": 3.0}, {"x": -2.0}]
    res = run_sweep(square, points, tmp_path, scheduler="inline", progress=False)
    assert [o.value["y"] for o in res] == [9.0, 1.0, 9.0, 4.0]
    np.testing.assert_array_equal(res[3].value["arr"], [0.0, -2.0, -4.0])
    assert (res.done, res.skipped, res.failed) == (3, 0, 0)  # the duplicate point runs once
    keys = {point_key(p, square) for p in points}
    assert {p.name for p in tmp_path.iterdir()} == {f"{k}.pkl" for k in keys}
    assert res[0].key == res[2].key and all(o.ok and not o.reused for o in res)


def test_rerun_skips_finished_points_and_runs_only_new_ones(tmp_path):
    first = run_sweep(square, [{"x": float(i)} for i in range(5)], tmp_path, scheduler="inline", progress=False)
    mtimes = {p.name: p.stat().st_mtime_ns for p in tmp_path.iterdir()}
    again = run_sweep(square, [{"x": float(i)} for i in range(7)], tmp_path, scheduler="inline", progress=False)
    assert (first.done, again.done, again.skipped, again.failed) == (5, 2, 5, 0)
    assert [o.reused for o in again] == [True] * 5 + [False] * 2
    assert all(tmp_path.joinpath(n).stat().st_mtime_ns == t for n, t in mtimes.items())  # not rewritten
    assert [o.value["y"] for o in again] == [float(i * i) for i in range(7)]


def test_stale_temporary_files_are_removed_and_corrupt_records_rerun(tmp_path):
    key = point_key({"x": 2.0}, square)
    (tmp_path / f".{key}.pkl.tmp-12345").write_bytes(b"half a pickle")
    store_path(tmp_path, key).write_bytes(b"not a pickle")
    res = run_sweep(square, [{"x": 2.0}], tmp_path, scheduler="inline", progress=False)
    assert (res.done, res.skipped) == (1, 0) and res[0].value["y"] == 4.0
    assert [p.name for p in tmp_path.iterdir()] == [f"{key}.pkl"]


def test_a_failing_point_is_recorded_and_the_sweep_goes_on(tmp_path):
    points = [{"x": float(i), "bad": 2.0} for i in range(4)]
    res = run_sweep(fail_on, points, tmp_path, scheduler="inline", retries=1, progress=False)
    assert (res.done, res.failed) == (3, 1)
    assert [o.status for o in res] == ["done", "done", "failed", "done"]
    assert res[2].error == "ValueError: x = 2.0 is the bad point" and res[2].attempts == 2
    assert res[2].value is None and res[3].value == {"y": 4.0}
    assert res.errors == {res[2].key: "ValueError: x = 2.0 is the bad point"}
    record = next(r for r in read_store(tmp_path) if r["status"] == "failed")
    assert "raise ValueError" in record["traceback"]
    rerun = run_sweep(fail_on, points, tmp_path, scheduler="inline", retries=0, progress=False)
    assert (rerun.done, rerun.skipped, rerun.failed) == (0, 3, 1)  # stored failures run again


def test_a_task_that_returns_no_mapping_fails_with_its_type(tmp_path):
    res = run_sweep(not_a_mapping, [{"x": 1.0}], tmp_path, scheduler="inline", retries=0, progress=False)
    assert res[0].error == "TypeError: the task returned list, not a mapping of values"


# --- progress ------------------------------------------------------------------------------------------------


def test_progress_callback_counts_and_eta(tmp_path):
    seen: list[SweepProgress] = []
    run_sweep(square, [{"x": 0.0, "delay": 0.01}], tmp_path, scheduler="inline", progress=False)
    run_sweep(square, [{"x": float(i), "delay": 0.01} for i in range(4)], tmp_path, scheduler="inline",
              progress=seen.append)
    assert [p.finished for p in seen] == [1, 2, 3, 4] and seen[0].skipped == 1 and seen[0].eta_s is None
    assert [p.done for p in seen] == [0, 1, 2, 3] and all(p.total == 4 for p in seen)
    # ETA = elapsed compute time / points run * points left: ~0.01 s per point here
    assert 0.005 < seen[1].eta_s / 2 < 0.5 and seen[-1].eta_s == 0.0


def test_progress_printer_writes_plain_lines_every_interval_when_not_a_tty():
    now = [0.0]
    out = io.StringIO()
    printer = ProgressPrinter(stream=out, interval_s=10.0, clock=lambda: now[0])
    for i, t in enumerate([0.0, 4.0, 9.9, 10.5, 12.0, 13.0], start=1):
        now[0] = t
        printer(SweepProgress(total=6, finished=i, done=i, skipped=0, failed=0, elapsed_s=t,
                              eta_s=(6 - i) * 2.0))
    lines = out.getvalue().splitlines()
    assert lines == [
        "sweep: 1/6 points (17 %), 1 run, 0 skipped, 0 failed, elapsed 0:00:00, ETA 0:00:10",
        "sweep: 4/6 points (67 %), 4 run, 0 skipped, 0 failed, elapsed 0:00:10, ETA 0:00:04",
        "sweep: 6/6 points (100 %), 6 run, 0 skipped, 0 failed, elapsed 0:00:13, ETA 0:00:00",
    ]


# --- on a dask cluster ---------------------------------------------------------------------------------------


def test_dask_sweep_equals_the_inline_sweep_and_reruns_skip(cluster, tmp_path):
    points = [{"x": float(i)} for i in range(12)]
    res = run_sweep(square, points, tmp_path / "d", scheduler=cluster, progress=False)
    ref = run_sweep(square, points, tmp_path / "i", scheduler="inline", progress=False)
    assert (res.done, res.skipped, res.failed) == (12, 0, 0)
    assert [o.value["y"] for o in res] == [o.value["y"] for o in ref]
    assert os.getpid() not in {o.value["pid"] for o in res}  # computed on the workers
    again = run_sweep(square, points, tmp_path / "d", scheduler=cluster, progress=False)
    assert (again.done, again.skipped) == (0, 12)


def test_dask_retries_a_raising_task_and_records_the_one_that_keeps_failing(cluster, tmp_path):
    marker = tmp_path / "m"
    marker.mkdir()
    res = run_sweep(flaky, [{"x": 1.0, "marker": str(marker)}], tmp_path / "a", scheduler=cluster, retries=1,
                    progress=False)
    assert res[0].ok and res[0].attempts == 2 and res[0].value == {"y": 2.0}
    marker2 = tmp_path / "m2"
    marker2.mkdir()
    res = run_sweep(flaky, [{"x": 1.0, "marker": str(marker2)}], tmp_path / "b", scheduler=cluster, retries=0,
                    progress=False)
    assert res[0].status == "failed" and res[0].error == "RuntimeError: transient failure"
    res = run_sweep(fail_on, [{"x": float(i), "bad": 1.0} for i in range(3)], tmp_path / "c",
                    scheduler=cluster, retries=2, progress=False)
    assert [o.status for o in res] == ["done", "failed", "done"] and res[1].attempts == 3


def test_submissions_in_flight_are_bounded(cluster, tmp_path):
    res = run_sweep(count_tasks, [{"x": float(i)} for i in range(40)], tmp_path, scheduler=cluster,
                    progress=False)
    most = max(o.value["tasks"] for o in res)
    assert res.done == 40 and most <= IN_FLIGHT_PER_THREAD * 2 + 1  # 2 workers x 1 thread (+1 just released)


def test_a_crashed_worker_point_is_retried_on_a_local_cluster(tmp_path):
    marker = tmp_path / "m"
    marker.mkdir()
    points = [{"x": float(i), "marker": str(marker), "victim": 3.0} for i in range(8)]
    res = run_sweep(die_once, points, tmp_path / "s", workers=2, retries=2, progress=False)
    assert (res.done, res.failed) == (8, 0)
    assert [o.value["y"] for o in res] == [3.0 * i for i in range(8)]
    died = int((marker / "died-3.0").read_text())  # the victim's first worker really exited
    assert not _pid_alive(died) and res[3].value["pid"] != died


# --- a killed driver; a real scheduler and workers --------------------------------------------------------

DRIVER = textwrap.dedent("""
    import sys
    from workbench.sweep import run_sweep
    from sweep_tasks import square

    if __name__ == "__main__":
        points = [{"x": float(i), "delay": 0.05} for i in range(int(sys.argv[2]))]
        sched = None if sys.argv[3] == "local" else sys.argv[3]
        r = run_sweep(square, points, sys.argv[1], scheduler=sched, workers=2, progress=False)
        print(r.done, r.skipped, r.failed)
""")


def test_kill_9_of_the_driver_then_rerun_gives_the_uninterrupted_table_and_leaves_no_worker(tmp_path):
    script = tmp_path / "driver.py"
    script.write_text(DRIVER)
    store, n = tmp_path / "store", 60
    proc = subprocess.Popen([sys.executable, str(script), str(store), str(n), "local"], env=ENV,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(store.glob("*.pkl"))) < 10:
        time.sleep(0.05)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    partial = list(read_store(store))
    assert 10 <= len(partial) < n
    workers = {r["worker_pid"] for r in partial}
    assert len(workers) == 2 and proc.pid not in workers
    deadline = time.monotonic() + 15
    while time.monotonic() < deadline and any(_pid_alive(p) for p in workers):
        time.sleep(0.1)
    assert not any(_pid_alive(p) for p in workers), "worker processes outlived the killed driver"
    out = subprocess.run([sys.executable, str(script), str(store), str(n), "local"], env=ENV,
                         capture_output=True, text=True, timeout=120, check=True).stdout.split()
    done, skipped, failed = map(int, out)
    assert skipped >= len(partial) and done + skipped == n and failed == 0
    points = [{"x": float(i), "delay": 0.05} for i in range(n)]
    keys = [point_key(p, "sweep_tasks:square") for p in points]
    assert sorted(p.name for p in store.iterdir()) == sorted(f"{k}.pkl" for k in keys)  # none missing or extra
    ref = run_sweep(square, points, tmp_path / "ref", scheduler="inline", progress=False)
    got = run_sweep(square, points, store, scheduler="inline", progress=False)  # all skipped: reads the store
    assert got.skipped == n
    for a, b in zip(got, ref, strict=True):
        assert a.key == b.key and a.value["y"] == b.value["y"]
        np.testing.assert_array_equal(a.value["arr"], b.value["arr"])


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_the_same_sweep_on_a_real_dask_scheduler_and_workers(tmp_path):
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    bindir = Path(sys.executable).parent
    procs = [subprocess.Popen([str(bindir / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                              cwd=tmp_path)]
    try:
        for _ in range(2):
            procs.append(subprocess.Popen(
                [str(bindir / "dask"), "worker", address, "--nthreads", "1", "--no-dashboard",
                 "--memory-limit", "0"], env=ENV, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                cwd=tmp_path))
        script = tmp_path / "driver.py"
        script.write_text(DRIVER)
        out = subprocess.run([sys.executable, str(script), str(tmp_path / "store"), "16", address], env=ENV,
                             capture_output=True, text=True, timeout=120)
        assert out.returncode == 0, out.stderr
        assert out.stdout.split() == ["16", "0", "0"]
        records = list(read_store(tmp_path / "store"))
        assert sorted(r["value"]["y"] for r in records) == sorted(float(i * i) for i in range(16))
        assert len({r["worker_pid"] for r in records}) == 2  # both remote workers took points
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()


def test_an_unreachable_scheduler_is_one_clear_error(tmp_path, monkeypatch):
    monkeypatch.setattr("workbench.sweep.CONNECT_TIMEOUT_S", 1.0)
    address = f"tcp://127.0.0.1:{_free_port()}"
    with pytest.raises(BadInputError, match=rf"^scheduler: cannot connect to {address} \("):
        run_sweep(square, [{"x": 1.0}], tmp_path, scheduler=address, progress=False)
