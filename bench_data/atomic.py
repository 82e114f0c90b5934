"""The one atomic-write helper: a file appears whole or not at all.

Every writer of the workbench (bench files, parameter files, compiled libraries, PDFs, JSON) writes to a
temporary sibling and renames it onto the target, so a crash, a full disk or a concurrent reader never sees half
a file, and a failure leaves no temporary behind.
"""

from __future__ import annotations

import contextlib
import os
import secrets
import shutil
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(target: str | Path) -> Iterator[Path]:
    """A temporary path next to `target` (same suffix, so libraries that look at it behave); renamed onto
    `target` when the block succeeds, removed when it fails."""
    target = Path(target)
    # Not mkstemp: the writer creates the file, with the usual permissions (mkstemp's are 0600).
    tmp = target.with_name(f".{target.stem}.{secrets.token_hex(6)}.tmp{target.suffix}")
    try:
        yield tmp
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def write_bytes_atomic(target: str | Path, data: bytes) -> Path:
    """Write `data` to `target` atomically; returns the target."""
    with atomic_path(target) as tmp:
        tmp.write_bytes(data)
    return Path(target)


def write_text_atomic(target: str | Path, text: str) -> Path:
    """Write UTF-8 `text` to `target` atomically; returns the target."""
    return write_bytes_atomic(target, text.encode("utf-8"))


def copy_atomic(source: str | Path, target: str | Path) -> Path:
    """Copy `source` onto `target` atomically (a concurrent process sees all or nothing)."""
    with atomic_path(target) as tmp:
        shutil.copyfile(source, tmp)
    return Path(target)
