"""`workbench bench inspect --out` writes a bench-inspect result folder the report can read."""

import json
import shutil
from pathlib import Path

from bench_data.checksums import sha256_file
from workbench.cli import main

SAMPLES = Path(__file__).resolve().parents[1] / "bench_data" / "samples" / "runs"


def test_inspect_writes_a_folder_with_every_run_and_its_checksum(tmp_path, capsys):
    out = tmp_path / "inspect"
    assert main(["-q", "bench", "inspect", str(SAMPLES / "nominal_sine.parquet"),
                 str(SAMPLES / "supply90_sine.csv"), "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    manifest = json.loads((out / "manifest.json").read_text())
    assert summary["kind"] == manifest["kind"] == "bench-inspect"
    assert summary["valid"] is True
    assert [Path(r["file"]).name for r in summary["runs"]] == ["nominal_sine.parquet", "supply90_sine.csv"]
    assert summary["runs"][1]["metadata"]["supply_fraction"] == 0.9
    for path, digest in manifest["inputs"].items():
        assert sha256_file(path) == digest


def test_an_invalid_file_exits_2_and_leaves_no_folder(tmp_path, capsys):
    bad = tmp_path / "empty.csv"
    bad.write_text("")
    shutil.copy(SAMPLES / "nominal_sine.parquet", tmp_path / "good.parquet")
    out = tmp_path / "inspect"
    assert main(["-q", "bench", "inspect", str(tmp_path / "good.parquet"), str(bad), "--out", str(out)]) == 2
    assert not out.exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.csv", "good.parquet"]
