"""Names from data made safe to use as file names, and paths read from a folder kept inside it.

A test id, run id or any metadata string may hold anything (`../../outside/EVIL`, `/etc/passwd`, `CON`, a
newline); it never becomes part of a path unchecked. `safe_name` maps it to a short name of a safe character set
(ASCII letters, digits, `-`, `_`, `.`; no leading dot), unique among the names already `taken`.
`inside(folder, name)` resolves a file name read from a folder's own files (a summary's `solver_log`, figures,
tables) and refuses one that leaves the folder.
"""

from __future__ import annotations

import hashlib
import re
import unicodedata
from collections.abc import MutableSet
from pathlib import Path, PurePosixPath, PureWindowsPath

from bench_data.errors import BadInputError

#: Longest name `safe_name` returns (file systems allow 255 bytes; room is left for a prefix and a suffix).
MAX_NAME = 80
_UNSAFE = re.compile(r"[^A-Za-z0-9_.-]+")
#: Device names Windows reserves whatever the extension (a folder may be copied there).
_RESERVED = {"con", "prn", "aux", "nul", *(f"com{i}" for i in range(1, 10)), *(f"lpt{i}" for i in range(1, 10))}


def safe_name(text: object, taken: MutableSet[str] | None = None, *, fallback: str = "run") -> str:
    """A file-name-safe, unique version of `text`.

    Characters outside ``[A-Za-z0-9_.-]`` become ``_`` (accents are stripped first), leading dots and
    underscores go, the result is at most `MAX_NAME` characters and never empty (`fallback`), never `.`/`..`
    or a reserved device name. When a name was changed or shortened, a short hash of the original text is
    appended so that two different texts do not collide. If `taken` is given, the result is made unique
    among its names (case-insensitively: ``_2``, ``_3``, ... appended) and added to it.

    Parameters
    ----------
    text
        The name from the data (converted with `str`).
    taken
        Names already used in the same folder; updated in place.
    fallback
        Name used when nothing safe is left of `text`.

    Returns
    -------
    str
        The safe name.
    """
    original = str(text)
    ascii_text = unicodedata.normalize("NFKD", original).encode("ascii", "ignore").decode("ascii")
    name = _UNSAFE.sub("_", ascii_text).lstrip("._-").rstrip(".")
    if not name or name.lower().split(".")[0] in _RESERVED:
        name = f"{fallback}_{name}" if name else fallback
    if name != original or len(name) > MAX_NAME:
        digest = hashlib.sha256(original.encode("utf-8", "surrogatepass")).hexdigest()[:8]
        name = f"{name[: MAX_NAME - 9]}-{digest}" if name != fallback else f"{fallback}-{digest}"
    if taken is not None:
        lowered = {t.lower() for t in taken}
        candidate, k = name, 2
        while candidate.lower() in lowered:
            candidate, k = f"{name}_{k}", k + 1
        name = candidate
        taken.add(name)
    return name


def inside(folder: str | Path, name: object, *, key: str) -> Path:
    """`folder / name`, resolved, when it stays inside `folder`; else `BadInputError` naming `key`.

    `name` must be a relative path (string) that, after following `..` and symbolic links, lies inside the
    resolved `folder`. The file need not exist.
    """
    root = Path(folder).resolve()
    if not isinstance(name, str) or not name.strip():
        raise BadInputError(root, f"key '{key}' must be a non-empty file name")
    if "\x00" in name or PurePosixPath(name).is_absolute() or PureWindowsPath(name).is_absolute() \
            or PureWindowsPath(name).drive:
        raise BadInputError(root, f"key '{key}' names '{name}', which is not a file inside the folder")
    target = (root / name).resolve()
    if target != root and root not in target.parents:
        raise BadInputError(root, f"key '{key}' names '{name}', which is not a file inside the folder")
    return target
