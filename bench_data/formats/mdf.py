"""ASAM MDF4 (asammdf, the optional `mdf` extra: `pip install "ehsa-workbench[mdf]"`): each channel group is a
time base (its master channel is the time); units from the channels. This package writes one channel group and
the exact metadata as JSON in the header comment (inside MDF's `<HDcomment><TX>` XML)."""

from __future__ import annotations

import contextlib
import gc
import inspect
import sys
from pathlib import Path

from bench_data import raw
from bench_data.errors import BadInputError
from bench_data.run import METADATA_KEY, BenchRun

_MISSING = "reading MDF4 needs asammdf, the optional 'mdf' extra: pip install 'ehsa-workbench[mdf]'"


def _asammdf(where: str):
    try:
        import asammdf
    except ImportError:
        raise BadInputError(where, _MISSING) from None
    return asammdf


def read(path: Path, where: str) -> raw.RawFile:
    asammdf = _asammdf(where)
    with open(path, "rb") as fh:
        if fh.read(3) != b"MDF":  # asammdf leaves a half-built object that complains when collected
            raise BadInputError(where, "not a readable MDF file (no MDF identification block)")
    mdf = None
    with _quiet_unraisable():
        # asammdf raises many kinds (struct.error, MdfException, ...) for a damaged file
        with contextlib.suppress(Exception):
            mdf = asammdf.MDF(str(path))
        gc.collect()
    if mdf is None:
        raise BadInputError(where, "not a readable MDF file (truncated or corrupt)")
    try:
        groups = [_group(mdf, gi) for gi in range(len(mdf.groups))]
        comment = mdf.header.comment
    except Exception:
        raise BadInputError(where, "not a readable MDF file (truncated or corrupt)") from None
    finally:
        mdf.close()
    stored = _stored_json(comment)
    return raw.RawFile(groups, stored_metadata=raw.load_metadata_json(stored, where) if stored else None)


@contextlib.contextmanager
def _quiet_unraisable():
    """asammdf's half-built object of a damaged file raises in `__del__`; keep that off the console."""
    hook = sys.unraisablehook
    sys.unraisablehook = lambda _: None
    try:
        yield
    finally:
        sys.unraisablehook = hook


def _group(mdf, gi: int) -> raw.RawGroup:
    group = mdf.groups[gi]
    name = group.channel_group.comment or group.channel_group.acq_name or f"group{gi}"
    master_index = mdf.masters_db.get(gi)
    signals = [raw.RawSignal("time", mdf.get_master(gi), "s")]
    for j, channel in enumerate(group.channels):
        if j == master_index:
            continue
        signal = mdf.get(group=gi, index=j, raw=False)
        signals.append(raw.RawSignal(channel.name, signal.samples, signal.unit or None))
    return raw.RawGroup(name, signals)


def _stored_json(comment: str) -> str | None:
    """The metadata JSON inside the header comment (plain text or `<HDcomment><TX>...</TX>`)."""
    import xml.etree.ElementTree as ET

    text = comment or ""
    if text.lstrip().startswith("<"):
        try:
            node = ET.fromstring(text).find("TX")
        except ET.ParseError:
            return None
        text = node.text or "" if node is not None else ""
    prefix = f"{METADATA_KEY}:"
    return text[len(prefix) :] if text.startswith(prefix) else None


def write(run: BenchRun, path: Path, units: str) -> None:
    asammdf = _asammdf(str(path))
    time = run.time
    signals = [
        asammdf.Signal(samples=raw.export_values(run, n, units), timestamps=time, name=n,
                       unit=raw.export_units(n, units))
        for n in run.names
        if n != "time"
    ]
    mdf = asammdf.MDF(version="4.10")
    try:
        mdf.header.comment = f"{METADATA_KEY}:{raw.metadata_json(run)}"
        # Times from the run, not "now", so the same run gives the same bytes.
        start = _start_time(run.metadata.date)
        mdf.header.start_time = start
        if signals:
            mdf.append(signals, comment="run")
        options = {}
        if "add_history_block" in inspect.signature(mdf.save).parameters:  # asammdf >= 8 stamps "now" on save
            from asammdf.blocks.v4_blocks import FileHistory

            history = FileHistory()
            history.time_stamp = start
            history.comment = "<FHcomment><TX>created</TX><tool_id>bench_data</tool_id></FHcomment>"
            mdf.file_history = [*mdf.file_history, history]
            options["add_history_block"] = False
        mdf.save(str(path), overwrite=True, **options)
    finally:
        mdf.close()


def _start_time(date: str):
    """The run's date as MDF's start time; MDF counts unsigned ns since 1970, so other dates get 1980-01-01."""
    from datetime import UTC, datetime

    fallback = datetime(1980, 1, 1, tzinfo=UTC)
    try:
        start = datetime.fromisoformat(date)
    except ValueError:
        return fallback
    start = start if start.tzinfo else start.replace(tzinfo=UTC)
    return start if datetime(1970, 1, 2, tzinfo=UTC) <= start <= datetime(2500, 1, 1, tzinfo=UTC) else fallback
