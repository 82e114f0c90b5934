"""Environment faults give one line and a clean exit (issue 15, item 4), through real subprocesses.

The compiled-code cache verifies a library against the SHA-256 and size recorded at build before loading it
(a truncated library is rebuilt, no SIGBUS), and a full cache disk leaves no temporary behind; compilation
pins `-ffp-contract=off`. Absurd sizes are refused against the memory budget of `bench_data.limits`, a
directory or binary file where a TOML file is expected and deeply nested metadata are one-line errors (these
through the CLI's `main` in this process: no signal or disk is involved).
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from tmpfs import mounted_tmpfs

from bench_data.limits import MEMORY_BUDGET_BYTES

ROOT = Path(__file__).resolve().parents[1]
SAMPLE = ROOT / "bench_data" / "samples" / "runs" / "supply90_sine.csv"

#: A tiny CasADi function compiled through the cache, evaluated and printed with all its digits.
_PROBE = textwrap.dedent("""
    import casadi as ca
    from workbench.simulation.compile import compile_functions
    x = ca.SX.sym("x", 3)
    fn = ca.Function("probe_fma", [x], [x[0] * x[1] + x[2]])
    (compiled,), ok = compile_functions([fn])
    print(ok, repr(float(compiled([1 + 2**-30, 1 - 2**-30, -1.0]))))
""")


def _env(**extra: str) -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(ROOT), **extra}


def _python(code: str, cwd: Path, **env: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, env=_env(**env), capture_output=True, text=True,
                          timeout=300)


def _cli(capsys, monkeypatch, cwd: Path, *args: str) -> tuple[int, list[str]]:
    """`workbench ARGS` in this process (no signal or disk is involved): exit code and stderr lines."""
    from workbench.cli import main

    monkeypatch.chdir(cwd)
    rc = main(list(args))
    return rc, capsys.readouterr().err.strip().splitlines()


def _snapshot(folder: Path) -> dict[str, bytes]:
    return {str(p.relative_to(folder)): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


needs_cc = pytest.mark.skipif(not any(os.access(os.path.join(d, "gcc"), os.X_OK)
                                      for d in os.environ.get("PATH", "").split(os.pathsep)),
                              reason="no C compiler")


@needs_cc
def test_a_truncated_library_in_the_cache_is_rebuilt_not_loaded(tmp_path):
    cache = tmp_path / "cache"
    first = _python(_PROBE, tmp_path, WORKBENCH_CODEGEN_CACHE=str(cache))
    assert first.returncode == 0, first.stderr
    assert first.stdout.split()[0] == "True"
    (library,) = cache.glob("probe_fma-*.so")
    good = library.read_bytes()
    library.write_bytes(good[: len(good) // 3])  # a crash or a full disk mid-write
    second = _python(_PROBE, tmp_path, WORKBENCH_CODEGEN_CACHE=str(cache))
    assert second.returncode == 0, second.stderr  # SIGBUS would be -7
    assert second.stdout == first.stdout
    assert library.read_bytes() == good  # rebuilt in place (the same code and flags give the same library)
    library.with_name(library.name + ".sha256").unlink()  # a library without its record is not trusted either
    third = _python(_PROBE, tmp_path, WORKBENCH_CODEGEN_CACHE=str(cache))
    assert third.returncode == 0 and third.stdout == first.stdout
    assert sorted(p.name for p in cache.iterdir()) == [library.name, library.name + ".sha256"]


@needs_cc
def test_generated_code_is_compiled_without_fused_multiply_add(tmp_path):
    """x0 * x1 + x2 with x0 x1 = 1 - 2^-60: rounded, the product is 1.0 and the sum 0.0; fused (one rounding)
    it is -2^-60. With `-mfma` (what `-march=native` turns on), the pinned `-ffp-contract=off` keeps 0.0; without
    the pin GCC fuses it."""
    if "fma" not in Path("/proc/cpuinfo").read_text(errors="replace").split():
        pytest.skip("this CPU has no FMA instructions")
    mfma = 'import workbench.simulation.compile as c\n_b = c.build_library\n' \
            'c.build_library = lambda fns, flags: _b(fns, flags=("-O2", "-mfma"))\n'
    pinned = _python(mfma + _PROBE, tmp_path, WORKBENCH_CODEGEN_CACHE="off")
    assert pinned.returncode == 0, pinned.stderr
    assert pinned.stdout.split() == ["True", "0.0"]
    unpinned = _python(mfma + "c.PINNED_FLAGS = ()\n" + _PROBE, tmp_path, WORKBENCH_CODEGEN_CACHE="off")
    assert unpinned.stdout.split() == ["True", repr(-(2.0**-60))]


@needs_cc
def test_a_full_cache_disk_leaves_no_temporary_library(tmp_path):
    with mounted_tmpfs(tmp_path / "small", "size=64k") as mount:
        filler = mount / "filler"
        with open(filler, "wb", buffering=0) as fh:  # fill the disk, leaving no room for a library
            try:
                while True:
                    fh.write(b"\0" * 4096)
                    fh.flush()
            except OSError:
                pass
        done = _python(_PROBE, tmp_path, WORKBENCH_CODEGEN_CACHE=str(mount))
        assert done.returncode == 0, done.stderr
        assert done.stdout.split() == ["True", "0.0"]  # compiled, loaded from the scratch folder
        assert sorted(p.name for p in mount.iterdir()) == ["filler"]


@pytest.mark.parametrize("args, line", [
    (["--rate", "1e9"], "error: duration x rate: implies 5e+08 output samples (373 GiB), beyond the memory "
                        "budget of 2 GiB (bench_data.limits.MEMORY_BUDGET_BYTES)"),
    (["--duration", "1e6 s"], "error: --duration: implies 2e+09 input knots (238 GiB), beyond the memory budget "
                              "of 2 GiB (bench_data.limits.MEMORY_BUDGET_BYTES)"),
    (["--step", "0 ms"], "error: --step: the fixed step must be a positive time in s, got 0"),
])
def test_absurd_simulation_sizes_are_refused_before_any_work(tmp_path, capsys, monkeypatch, args, line):
    assert MEMORY_BUDGET_BYTES == 2 * 2**30
    rc, err = _cli(capsys, monkeypatch, tmp_path, "-q", "simulate", "--scenario", "step", "--duration", "0.5 s",
                   *args, "--out", "sim")
    assert rc == 2
    assert err == [line]
    assert list(tmp_path.iterdir()) == []


def test_absurd_resampling_is_refused(tmp_path, capsys, monkeypatch):
    rc, (line,) = _cli(capsys, monkeypatch, tmp_path, "bench", "convert", str(SAMPLE), "out.parquet",
                       "--resample", "1e12")
    assert rc == 2
    assert line.startswith("error: --resample: implies 7.98e+11 samples (") and line.endswith(
        "GiB), beyond the memory budget of 2 GiB (bench_data.limits.MEMORY_BUDGET_BYTES)")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("depth, message", [
    (100_000, "run metadata: is nested too deeply to read"),
    (500, "run metadata: is nested more than 32 levels deep"),
])
def test_deeply_nested_csv_metadata_is_one_line(tmp_path, capsys, monkeypatch, depth, message):
    lines = SAMPLE.read_text().splitlines()
    stored = lines[0].split(": ", 1)[0]  # "# bench_data.metadata"
    nested = '{"extra": {"a": ' + "[" * depth + "]" * depth + "}}"
    deep = tmp_path / "deep.csv"
    deep.write_text("\n".join([f"{stored}: {nested}", *lines[1:]]) + "\n")
    before = _snapshot(tmp_path)
    rc, err = _cli(capsys, monkeypatch, tmp_path, "bench", "convert", str(deep), "out.parquet")
    assert rc == 2
    assert err == [f"error: {deep}: {message}"]
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("make", ["directory", "binary"])
@pytest.mark.parametrize("command, what", [
    (["simulate", "--scenario", "step", "--out", "o", "--params-file"], "parameter"),
    (["simulate", "--out", "o", "--scenario"], "scenario"),
    (["bench", "generate", "--unit", "1", "--out", "o", "--config"], "configuration"),
    (["bench", "generate", "--out", "o", "--unit"], "unit"),
])
def test_a_directory_or_binary_file_where_toml_is_expected(tmp_path, capsys, monkeypatch, command, what, make):
    given = tmp_path / "given.toml"
    if make == "directory":
        given.mkdir()
        (given / "keep.txt").write_text("user data")
        expected = f"error: {given}: is a directory, not a {what} file"
    else:
        given.write_bytes(b"\x7fELF\x00\x01\x02binary")
        # a unit file is a parameter file
        expected = f"error: {given}: not a text file ({what.replace('unit', 'parameter')} files are UTF-8 TOML)"
    before = _snapshot(tmp_path)
    rc, err = _cli(capsys, monkeypatch, tmp_path, *command, str(given))
    assert rc == 2
    assert err == [expected]
    assert _snapshot(tmp_path) == before and not (tmp_path / "o").exists()
