"""The twin's ground-truth log and run record: typed, so no one parses strings.

``events.jsonl`` (``tendernet world --events``) holds one :class:`TwinEvent` per line;
``record.json`` (``--record``) a :class:`TwinRecord`: the layout, every robot's trail
sampled on the simulated clock, and the same events.  Reports (``tendernet run``) and
pictures (``tendernet replay``) read these, and only through :func:`read_events` /
:func:`read_record`, which fail with a one-line :class:`TwinLogError`.

Evolution rules as for the wire: new fields get defaults, nothing is re-typed.
"""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Literal

import msgspec

from tendernet.protocol.errors import TendernetError

TwinEventKind = Literal["goto", "arrived", "pick", "place", "done", "cancel", "cancelled", "rejected",
                        "contact", "yield", "charge", "charged", "empty"]


class TwinLogError(TendernetError, ValueError):
    """A twin event log or record that cannot be read; the message names the file."""


class TwinEvent(msgspec.Struct, frozen=True, kw_only=True):
    """One thing that really happened in the twin, at simulated time ``t``."""

    t: float
    robot: str
    kind: TwinEventKind
    cmd_id: str = ""
    job_id: str = ""  # the contract a command served, when the driver said so
    x: float = 0.0  # where the robot was
    y: float = 0.0
    target: tuple[float, float] | None = None  # goto: where it was sent
    length_m: float = 0.0  # goto: the planned path length
    pieces: int = 0  # pick / place
    dwell_s: float = 0.0  # pick / place: the arm's dwell
    other: str = ""  # contact / yield: the other robot
    reason: str = ""  # rejected: why
    soc: float | None = None  # charge / charged: the state of charge then
    charger: int = -1  # charge: which charger point (protocol/chargers.py)


class RobotRecord(msgspec.Struct, frozen=True, kw_only=True):
    radius: float
    start: tuple[float, float]


class TwinRecord(msgspec.Struct, kw_only=True):
    layout: str
    t_end: float
    robots: dict[str, RobotRecord]
    trails: dict[str, list[tuple[float, float, float]]]  # robot -> [(t, x, y)]
    events: list[TwinEvent]
    contacts: int = 0  # robot-robot touches, each counted once
    contacts_per_robot_hour: float = 0.0  # ... per robot and simulated hour
    # with a battery: robot -> [(t, state of charge)] sampled like the trails, fractions of a
    # full charge drawn, and the lowest state of charge reached
    soc: dict[str, list[tuple[float, float]]] = {}
    energy_used: dict[str, float] = {}
    soc_min: dict[str, float] = {}


_EVENT = msgspec.json.Decoder(TwinEvent)
_RECORD = msgspec.json.Decoder(TwinRecord)
_ENC = msgspec.json.Encoder()


def event_line(event: TwinEvent) -> bytes:
    return _ENC.encode(event) + b"\n"


def read_events(path: Path) -> list[TwinEvent]:
    try:
        lines = path.read_bytes().splitlines()
    except OSError as exc:
        raise TwinLogError(f"{path}: cannot read ({exc.strerror})") from None
    out = []
    for k, line in enumerate(lines):
        if not line.strip():
            continue
        try:
            out.append(_EVENT.decode(line))
        except (msgspec.DecodeError, RecursionError) as exc:  # deep nesting: RecursionError (issue 9)
            raise TwinLogError(f"{path}:{k + 1}: not a twin event ({exc})") from None
    return out


def write_events(path: Path, events: Iterable[TwinEvent], append: bool = True) -> None:
    with path.open("ab" if append else "wb") as fh:
        for e in events:
            fh.write(event_line(e))


def read_record(path: Path) -> TwinRecord:
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise TwinLogError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        return _RECORD.decode(data)
    except (msgspec.DecodeError, RecursionError) as exc:
        raise TwinLogError(f"{path}: not a twin record ({exc})") from None


def write_record(path: Path, record: TwinRecord) -> None:
    path.write_bytes(_ENC.encode(record))
