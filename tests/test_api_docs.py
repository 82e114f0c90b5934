"""The snippets of docs/API.md run as written (from the repository root, in a scratch copy of `out/`)."""

from __future__ import annotations

import os
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SNIPPETS = re.findall(r"```python\n(.*?)```", (ROOT / "docs" / "API.md").read_text(encoding="utf-8"), re.S)


def test_the_api_page_has_its_snippets():
    assert len(SNIPPETS) >= 3


@pytest.mark.parametrize("code", SNIPPETS, ids=[s.splitlines()[0][:40] for s in SNIPPETS])
def test_snippet_runs(code, tmp_path, monkeypatch, capsys):
    # Run from a folder whose `bench_data` points at the repository's, so relative paths read as documented
    # and every `out/...` lands in the test's scratch folder.
    (tmp_path / "bench_data").symlink_to(ROOT / "bench_data")
    monkeypatch.chdir(tmp_path)
    exec(compile(code, "docs/API.md", "exec"), {"__name__": "__api_doc__"})
    printed = capsys.readouterr().out
    assert printed.strip(), "every snippet prints what it computed"
    written = [p for p in (tmp_path / "out").glob("*")] if (tmp_path / "out").exists() else []
    for folder in written:
        assert (folder / "manifest.json").is_file()
    assert os.getcwd() == str(tmp_path)
