"""What is in a raw bench file before any channel map: each stored signal's group, name, unit, samples and rate,
a guess of its vocabulary name, and a starter channel map to edit (`workbench bench channels FILE`).

Nothing here converts or validates values: the listing shows the file as it is, so an engineer can write the map
that `read_run` then applies.
"""

from __future__ import annotations

import math
import re
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from bench_data.channels import CHANNELS
from bench_data.errors import BadInputError


@dataclass(frozen=True)
class RawChannel:
    """One signal as stored: `group` ("" without groups), `name` (as written, a `[unit]` suffix removed),
    `unit` (the file's, None if it gives none), `samples`, `rate` (Hz, of its group's time; NaN if unknown),
    `dtype`, and `guess`, the vocabulary name it probably is (None if no guess)."""

    group: str
    name: str
    unit: str | None
    samples: int
    rate: float
    dtype: str
    guess: str | None

    @property
    def key(self) -> str:
        """Its key in a channel map: `group/name` inside a group, else `name`."""
        return f"{self.group}/{self.name}" if self.group else self.name


@dataclass(frozen=True)
class ChannelListing:
    """The raw channels of one file, its format, its attributes (rig metadata) and its sidecar map, if any."""

    file: str
    format: str
    channels: tuple[RawChannel, ...]
    attributes: dict[str, Any]
    sidecar: str | None

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["attributes"] = {k: str(v) for k, v in self.attributes.items()}
        out["starter_map"] = self.starter_map()
        return out

    def starter_map(self) -> str:
        """A channel-map TOML to edit: one line per stored channel with its guessed vocabulary name ("?" where
        there is no guess, which `load_channel_map` refuses until it is replaced or the line deleted)."""
        stem = Path(self.file).name
        lines = [
            f"# Starter channel map for {stem} (from `workbench bench channels`): check every line.",
            "# name: a channel of the vocabulary (bench_data/channels.py); '?' = no guess: name it or delete the",
            "# line and set unmapped = \"ignore\". unit: the unit of the stored values; a sensor giving volts or",
            "# counts needs scale (and offset): value in unit = scale * raw + offset.",
            "[channels]",
        ]
        taken: set[str] = set()
        for ch in self.channels:
            guess = ch.guess if ch.guess and (ch.guess not in taken or ch.guess == "time") else None
            if guess:
                taken.add(guess)
            fields = [f'name = "{guess or "?"}"']
            rate = f"{ch.rate:.6g} Hz" if math.isfinite(ch.rate) else "rate unknown"
            notes = [f"{ch.samples} samples, {rate}"]
            if guess and guess != ch.name:
                notes.append("name guessed")
            if ch.unit:
                fields.append(f'unit = "{ch.unit}"')
            elif guess:
                fields.append(f'unit = "{CHANNELS[guess].eng_unit}"')
                notes.append("unit not in the file: guessed")
            note = "; ".join(notes)
            lines.append(f'"{_escape(ch.key)}" = {{ {", ".join(fields)} }}  # {note}')
        lines += [
            "",
            "[metadata]  # run metadata the file does not carry (numbers SI, or text with a unit)",
            '# serial_number = "SN-..."',
            '# nominal_supply_pressure = "345 bar"  # if no one says, 345 bar is assumed (with a warning)',
            "# supply_fraction = 1.0",
            "",
            "[options]",
            'unmapped = "error"  # or "ignore": drop the file channels this map does not name',
            "",
        ]
        return "\n".join(lines)


def _escape(text: str) -> str:
    return text.replace("\\", "\\\\").replace('"', '\\"')


#: Name patterns (lower case, separators as "_") that suggest a vocabulary channel, tried in order. A guess
#: only: the starter map says so, and the engineer confirms it.
_GUESSES: tuple[tuple[str, str], ...] = (
    (r"^(time|zeit|t|timestamp|temps|tiempo|tid)(_s)?$", "time"),
    (r"(cmd|command|soll|setpoint|demand|sp)", "position_command"),
    (r"spool|schieber|sv_pos|valve_pos", "spool_position"),
    (r"mode", "mode_valve_position"),
    (r"lvdt.*(v1|sec1|_1$)", "rod_lvdt_v1"),
    (r"lvdt.*(v2|sec2|_2$)", "rod_lvdt_v2"),
    (r"lvdt|rod|stroke|ist_pos|^pos|position|^x$", "rod_position"),
    (r"(^|_)(dp|delta_p|p_diff|diff)", "delta_p"),
    (r"sup|^ps$|supply|versorg|p_s$|p_p$", "supply_pressure"),
    (r"ret|^pr$|return|tank|ruecklauf|p_t$|p_r$", "return_pressure"),
    (r"(^|_)(p_?a|p_?1|chamber_?a|chamber_?1|pa)($|_)", "p1"),
    (r"(^|_)(p_?b|p_?2|chamber_?b|chamber_?2|pb)($|_)", "p2"),
    (r"(^|_)(i|cur|current|coil)_?(sv)?_?1|coil_?1", "coil_current_1"),
    (r"(^|_)(i|cur|current|coil)_?(sv)?_?2|coil_?2", "coil_current_2"),
    (r"oil|temp|^t_", "oil_temperature"),
    (r"force|kraft|load|^f_", "load_force"),
    (r"flow|bypass|q_leak|leak", "bypass_flow"),
)


def guess_channel(name: str, unit: str | None = None) -> str | None:
    """The vocabulary channel a stored name probably is: the name itself if it is one, else the first pattern
    of `_GUESSES` that matches and whose quantity agrees with `unit` when the file gives one."""
    if name in CHANNELS:
        return name
    norm = re.sub(r"[^a-z0-9]+", "_", name.lower()).strip("_")
    for pattern, channel in _GUESSES:
        if re.search(pattern, norm) and _unit_fits(unit, channel):
            return channel
    return "time" if unit is not None and unit.strip() == "s" else None


def _unit_fits(unit: str | None, channel: str) -> bool:
    """Whether `unit` measures the quantity of `channel` (True when unknown: volts and counts are scaled)."""
    if unit is None or not unit.strip():
        return True
    from bench_data.units import conversion

    try:
        si = conversion(unit).si_unit
    except BadInputError:
        return True
    return si == CHANNELS[channel].si_unit or si in ("V", "1")


def list_channels(path: str | Path) -> ChannelListing:
    """The stored channels of a bench file of any supported format, as they are (no channel map applied).

    Raises
    ------
    BadInputError
        Naming the file, when it does not exist, is empty, has an unknown type or cannot be read.
    """
    from bench_data.channel_map import sidecar_path
    from bench_data.formats import format_module
    from bench_data.io import file_format, split_header
    from bench_data.run import measured_sample_rate

    where = str(path)
    fmt = file_format(path)
    p = Path(path)
    if not p.is_file():
        raise BadInputError(where, "no such file" if not p.exists() else "is not a file")
    if p.stat().st_size == 0:
        raise BadInputError(where, "empty file")
    raw = format_module(fmt).read(p, where)
    channels: list[RawChannel] = []
    for group in raw.groups:
        parsed = []
        for signal in group.signals:
            base, header_unit = split_header(signal.name)
            unit = header_unit if header_unit is not None else signal.unit
            values = np.asarray(signal.values)
            parsed.append((base, unit, values, guess_channel(base, unit)))
        time = next((v for b, _, v, g in parsed if g == "time" and v.dtype.kind in "iuf"), None)
        rate = measured_sample_rate(np.asarray(time, dtype=float).reshape(-1)) if time is not None else math.nan
        for base, unit, values, guess in parsed:
            channels.append(RawChannel(group.name, base, unit, int(values.size), float(rate), values.dtype.name,
                                       guess))
    sidecar = sidecar_path(p)
    return ChannelListing(where, fmt, tuple(channels), dict(raw.attrs), str(sidecar) if sidecar else None)
