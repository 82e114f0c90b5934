"""Every command's help examples and every line of the README's bench session run, from the repository root,
in one session (a scratch folder holding links to the repository's shipped folders, so `out/` lands there):
the examples in list order, each once. An example that takes minutes runs as its `short` line (the same
command, flags and `--out` on smaller inputs, `workbench/cli/examples.py`); a README line that takes minutes as
the help example `README_SHORT` names; every other line exactly as written. The one campaign, the one fit and
the one quick demo of this session serve every line after them. The CPU seconds of each line (this process and
its finished child processes) are printed with -s (`pytest -s`), the slowest first."""

import re
import shlex
import sys
from pathlib import Path

import pytest

from workbench.cli.examples import EXAMPLES, README_SHORT

sys.path.insert(0, str(Path(__file__).resolve().parent))
from examples_session import DEMO_LINE, ROOT, _words, readme_session  # noqa: E402

#: Flags a short line may change or add (the size of the inputs), beside the input files it may substitute.
SIZE_FLAGS = {"--parameters", "--pressures", "--loads", "--leakages", "--duration", "--quick"}


@pytest.fixture(scope="module")
def session(examples_session):
    folder, ran, _ = examples_session
    return folder, ran


@pytest.mark.slow
def test_every_help_example_runs(session):
    folder, ran = session
    for examples in EXAMPLES.values():
        for ex in examples:
            rc, err, _, _ = ran[shlex.join(_words(ex.tested))]
            assert rc == 0, f"{ex.tested}\n{err[-2000:]}"
    assert (folder / "out" / "inspect" / "manifest.json").is_file()
    assert (folder / "out" / "campaign" / "manifest.json").is_file()  # bench generate: a result folder
    assert (folder / "out" / "report.pdf").is_file() and (folder / "out" / "unit.fmu").is_file()
    assert (folder / "out" / "demo-quick" / "report.pdf").is_file()
    assert (folder / "out" / "prognosis" / "summary.json").is_file()
    # the demo, redirected: a plain line with an ETA at every stage and at least every 10 s between them (20 s
    # allowed on a loaded machine: the heartbeat is a thread)
    lines = [m for m in re.finditer(r"demo: (\d)/8 \(\d+ %\), (\d+):(\d\d) elapsed, (ETA \d+:\d\d|done)",
                                    ran[shlex.join(_words(DEMO_LINE))][1])]
    assert {int(m.group(1)) for m in lines} == set(range(9)) and lines[-1].group(4) == "done"
    elapsed = [int(m.group(2)) * 60 + int(m.group(3)) for m in lines]
    assert max(b - a for a, b in zip(elapsed, elapsed[1:], strict=False)) <= 20


@pytest.mark.slow
def test_every_readme_line_runs(session):
    folder, ran = session
    lines = readme_session()
    assert len(lines) >= 9
    for line in lines:
        rc, err, _, _ = ran[shlex.join(_words(README_SHORT.get(line, line)))]
        assert rc == 0, f"{line}\n{err[-2000:]}"
    # the 60 s simulation the README sizes: the bench channels, about 5.6 MB
    size = (folder / "out" / "sim" / "signals.parquet").stat().st_size
    assert 3e6 < size < 8e6
    err = ran[next(shlex.join(_words(x)) for x in lines if "bench-sequence" in x)][1]
    assert "leakage 3.03 L/min at 270 bar = seal gap 23.4 um at 40 °C" in err


@pytest.mark.slow
def test_the_fit_prints_every_figure_in_its_engineering_unit(session, capsys):
    """The suite's one fit (`out/fit`): its terminal lines and --json give each estimate in the parameter's
    engineering unit (uWb for the magnet flux), converted from the SI of summary.json by hand."""
    import json

    from workbench.cli.fit import _render, engineering_parameters

    folder, _ = session
    summary = json.loads((folder / "out" / "fit" / "summary.json").read_text())
    si = {p["name"]: p for p in summary["parameters"]}
    shown = engineering_parameters(summary["parameters"])
    flux = next(p for p in shown if p["name"] == "magnet_flux")
    assert flux["unit"] == "uWb" and flux["si_unit"] == "Wb"
    for key in ("estimate", "nominal", "ci95_low", "ci95_high", "std"):
        assert flux[key] == pytest.approx(si["magnet_flux"][key] * 1e6, rel=1e-12), key
    _render({**summary, "parameters": shown})
    text = capsys.readouterr().out
    from workbench.model.parameters import ParameterSet

    table = ParameterSet.nominal()
    for p in shown:
        assert p["unit"] == table.spec(p["name"]).eng_unit, p["name"]
        estimate = re.escape(f"{p['estimate']:.6g}")
        assert re.search(rf"{p['name']}\s+{estimate} {re.escape(p['unit'])}  \[", text), p["name"]
    for line in text.splitlines():
        if line.strip().startswith("validation"):
            assert re.fullmatch(r"\s+validation \S+: (\S+ -?[0-9.]+ %(, )?)+", line), line


def test_short_lines_differ_from_theirs_only_in_the_size_of_the_inputs():
    pairs = [(ex.line, ex.short) for examples in EXAMPLES.values() for ex in examples if ex.short]
    pairs += list(README_SHORT.items())
    for line, short in pairs:
        a, b = _words(line), _words(short)
        assert a[:2] == b[:2], (line, short)  # the same command
        if "--out" in a:  # the same result folder (a line without one writes the command's default folder)
            assert b[b.index("--out") + 1] == a[a.index("--out") + 1], (line, short)
        flags = {w for w in b if w.startswith("--")} - {w for w in a if w.startswith("--")}
        assert flags <= SIZE_FLAGS | {"--params", "--out"}, (line, short, flags)
    for ex in (ex for examples in EXAMPLES.values() for ex in examples):
        assert not ex.short or ex.slow, ex.line  # only a slow example runs shorter


def test_examples_name_only_shipped_files_or_earlier_outputs():
    written: set[str] = set()
    for line in [ex.line for examples in EXAMPLES.values() for ex in examples]:
        words = _words(line)
        for i, word in enumerate(words):
            if words[i - 1] in ("--out", "--map-out") or word.startswith("out/"):
                if words[i - 1] not in ("--out", "--map-out") and word not in written and \
                        not (words[1] == "bench" and words[2] == "convert" and i == 4):
                    assert any(word == w or word.startswith(w + "/") for w in written), (line, word)
                written.add(word)
            elif "/" in word and not word.startswith(("-", "tcp:")) and not set("=, ") & set(word):
                assert (ROOT / word).exists(), (line, word)


def test_slow_examples_say_how_long_they_take():
    for path in ("fit", "demo", "phm fleet", "design-test"):
        assert all(ex.slow for ex in EXAMPLES[path]), path
    assert all("quiet machine" in ex.what for ex in EXAMPLES["fit"])  # the help says how long it takes
