"""The README's code blocks: the first is exactly `make demo` and `make test`; every line of the bench session
names a real command with real flags and only shipped files (or outputs of an earlier line). Every line runs, in
one session with the help examples, in tests/test_usability_examples.py (the full campaign and the whole-campaign
fit as the help examples `README_SHORT` names)."""

import re
import shlex
from pathlib import Path

from workbench.cli import main

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"```sh\n(.*?)```", README, flags=re.S)
GROUPS = ("bench", "doe", "phm")


def _commands(block: str) -> list[list[str]]:
    joined = re.sub(r"\\\n\s*", " ", block)
    return [shlex.split(line, comments=True) for line in joined.splitlines() if line.strip()]


def _path(words: list[str]) -> str:
    return " ".join(words[1:3]) if words[1] in GROUPS else words[1]


def test_the_first_block_is_exactly_make_demo_and_make_test():
    assert BLOCKS[0].splitlines() == ["make demo", "make test"]
    assert "about 5 minutes" in README.split("```", 3)[2]  # the text after it says what the first run costs


SESSION = _commands(next(b for b in BLOCKS if "workbench bench" in b))


def test_the_session_uses_real_commands_flags_and_shipped_files(capsys):
    written: list[str] = []
    for words in SESSION:
        assert words[0] == "workbench"
        path = _path(words)
        assert main([*path.split(), "--help"]) == 0, path
        shown = capsys.readouterr().out
        for word in words:
            if word.startswith("--"):
                assert word in shown, (path, word)
        for i, word in enumerate(words):
            if words[i - 1] == "--out" or (path == "bench convert" and i == 4):
                written.append(word)
            elif word.startswith("out/"):
                assert any(word.startswith(w) for w in written), (words, word)
            elif "/" in word and not set("=, ") & set(word):
                assert (ROOT / word).exists(), (words, word)
