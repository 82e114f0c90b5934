"""NI TDMS (npTDMS): a group per time base; each channel's unit in its `unit_string` property (NI convention).
A group's time is its `time` channel or, for waveform channels, `wf_start_offset + k * wf_increment`. Root
properties naming `RunMetadata` fields are metadata, others go to `metadata.extra`; this package writes one group
`run` with an explicit `time` channel and the exact metadata as JSON in the root property `bench_data.metadata`."""

from __future__ import annotations

import contextlib
import logging
from pathlib import Path

import numpy as np

from bench_data import raw
from bench_data.errors import BadInputError
from bench_data.run import METADATA_KEY, BenchRun

GROUP = "run"
_SKIP_ROOT = {"name", METADATA_KEY}


def read(path: Path, where: str) -> raw.RawFile:
    import struct

    from nptdms import TdmsFile

    with _tdms_warnings() as warned:
        try:
            tdms = TdmsFile.read(path)
        except (ValueError, OSError, EOFError, KeyError, IndexError, TypeError, struct.error, UnicodeDecodeError):
            raise BadInputError(where, "not a readable TDMS file (truncated or corrupt)") from None
    if warned:  # npTDMS reads what it can of a short last segment and only logs it
        raise BadInputError(where, "not a readable TDMS file (truncated: the last segment is incomplete)")
    groups = []
    for group in tdms.groups():
        signals = []
        for channel in group.channels():
            unit = channel.properties.get("unit_string")
            signals.append(raw.RawSignal(channel.name, channel[:], str(unit) if unit is not None else None))
        names = {s.name.split("[")[0].strip() for s in signals}
        if signals and "time" not in names:
            waveform = _waveform_time(group.channels()[0])
            if waveform is not None:
                signals.insert(0, raw.RawSignal("time", waveform, "s"))
        groups.append(raw.RawGroup(group.name, signals))
    props = tdms.properties
    attrs = {k: v for k, v in props.items() if k not in _SKIP_ROOT}
    stored = props.get(METADATA_KEY)
    metadata = raw.load_metadata_json(stored, where) if stored else None
    return raw.RawFile(groups, attrs=attrs, stored_metadata=metadata)


@contextlib.contextmanager
def _tdms_warnings():
    """Collect the warnings npTDMS logs while reading, instead of letting its console handler print them."""
    from nptdms.log import log_manager

    records: list[logging.LogRecord] = []
    handler = logging.Handler(logging.WARNING)
    handler.emit = records.append  # type: ignore[method-assign]
    loggers = list(log_manager.loggers.values())
    for logger in loggers:
        logger.removeHandler(log_manager.console_handler)
        logger.addHandler(handler)
    try:
        yield records
    finally:
        for logger in loggers:
            logger.removeHandler(handler)
            logger.addHandler(log_manager.console_handler)


def _waveform_time(channel) -> np.ndarray | None:
    props = channel.properties
    if "wf_increment" not in props:
        return None
    start = float(props.get("wf_start_offset", 0.0))
    return start + np.arange(len(channel)) * float(props["wf_increment"])


def write(run: BenchRun, path: Path, units: str) -> None:
    from nptdms import ChannelObject, GroupObject, RootObject, TdmsWriter

    objects = [RootObject(properties={METADATA_KEY: raw.metadata_json(run)}), GroupObject(GROUP)]
    for name in run.names:
        data = np.ascontiguousarray(raw.export_values(run, name, units), dtype=np.float64)
        objects.append(ChannelObject(GROUP, name, data, properties={"unit_string": raw.export_units(name, units)}))
    with TdmsWriter(str(path)) as writer:
        writer.write_segment(objects)
