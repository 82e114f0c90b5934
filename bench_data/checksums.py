"""SHA-256 of files, used for bench-run provenance and result-folder manifests."""

from __future__ import annotations

import hashlib
import json
from pathlib import Path


def sha256_file(path: str | Path, chunk_size: int = 1 << 20) -> str:
    """Hex SHA-256 digest of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        while block := fh.read(chunk_size):
            digest.update(block)
    return digest.hexdigest()


#: Manifest key holding the digest of the manifest's own content (`manifest_digest`).
SELF_DIGEST_KEY = "manifest_sha256"


def manifest_digest(manifest: dict) -> str:
    """SHA-256 of a manifest's content without its `SELF_DIGEST_KEY`: canonical JSON (sorted keys, no spaces),
    so a manifest read back from its file gives the same digest as the one written."""
    body = {k: v for k, v in manifest.items() if k != SELF_DIGEST_KEY}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), allow_nan=False)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()
