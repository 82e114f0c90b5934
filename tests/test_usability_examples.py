"""Every command's help examples run as written from the repository root (in a scratch folder holding the
repository's shipped files, so `out/` lands there). Examples marked slow (a fit, a fleet, the demo, a 48-point
DOE, an FMU) run only with EHSA_SLOW_EXAMPLES=1."""

import os
import shlex
from pathlib import Path

from workbench.cli import main
from workbench.cli.examples import EXAMPLES

ROOT = Path(__file__).resolve().parents[1]
SLOW = os.environ.get("EHSA_SLOW_EXAMPLES") == "1"


def _lines(slow: bool) -> list[str]:
    return [ex.line for examples in EXAMPLES.values() for ex in examples if slow or not ex.slow]


def test_the_fast_examples_run_as_written_in_order(repository_copy, capsys):
    for line in _lines(slow=SLOW):
        words = shlex.split(line)
        assert words[0] == "workbench"
        rc = main(words[1:])
        captured = capsys.readouterr()
        assert rc == 0, f"{line}\n{captured.err[-2000:]}"
    assert (repository_copy / "out" / "inspect" / "manifest.json").is_file()
    assert (repository_copy / "out" / "campaign" / "manifest.json").is_file()  # bench generate: a result folder
    assert (repository_copy / "out" / "report.pdf").is_file()


def test_examples_name_only_shipped_files_or_earlier_outputs():
    written: set[str] = set()
    for line in _lines(slow=True):
        words = shlex.split(line)
        for i, word in enumerate(words):
            if words[i - 1] in ("--out", "--map-out") or word.startswith("out/"):
                if words[i - 1] not in ("--out", "--map-out") and word not in written and \
                        not (words[1] == "bench" and words[2] == "convert" and i == 4):
                    assert any(word == w or word.startswith(w + "/") for w in written), (line, word)
                written.add(word)
            elif "/" in word and not word.startswith(("-", "tcp:")) and not set("=, ") & set(word):
                assert (ROOT / word).exists(), (line, word)


def test_the_demo_and_fit_examples_are_marked_slow_with_their_time():
    for path in ("fit", "demo", "phm fleet", "doe run"):
        assert all(ex.slow for ex in EXAMPLES[path]), path
    assert all("quiet machine" in ex.what for ex in EXAMPLES["fit"])  # the help says how long it takes
