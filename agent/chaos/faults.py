"""Process and network faults as values, parsed from ``ACTION:TARGET@PHASE[/SECONDS][:JOURNAL]``.

```
kill:tenderer@allocating          SIGKILL the order's tenderer while jobs are being awarded
stop:contractor@settled/6         once settled, SIGSTOP a robot holding jobs for 6 s, then SIGCONT
restart:tenderer@allocating/3     SIGKILL, 3 s down, restart it with its journal
restart:contractor@settled/3:garbage   the same, its journal overwritten with garbage first
fleet-restart:contractor@settled/1:truncate   stop every agent, cut the contractor's journal short,
                                  start them all again 1 s later
cut:tenderer@allocating/6         take its host's link down for 6 s (network namespaces)
split:half@allocating/6           half the fleet on another bridge for 6 s (network namespaces)
impostor:any@ready                a second agent with a live robot's id, on another endpoint
```
Targets: ``bidder`` (a live robot that is not the tenderer and holds the fewest jobs),
``contractor`` (the non-tenderer holding the most), ``tenderer`` (the robot whose
contracts answer says it tenders the order), ``half`` (``split`` only), ``any`` (seeded).
Phases: ``ready`` (before the order), ``start`` (just after it is submitted),
``allocating`` (a quarter of its jobs held, not all), ``settled`` (every job held once and
the tenderer says settled).  Everything here is pure; the campaign carries faults out.
"""

from __future__ import annotations

import random
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, get_args

__all__ = ["PHASES", "Action", "Corruption", "Phase", "ProcessFault", "Target", "corrupt_journal", "parse_fault"]

Action = Literal["kill", "stop", "restart", "fleet-restart", "cut", "split", "impostor"]
Target = Literal["bidder", "contractor", "tenderer", "half", "any"]
Phase = Literal["ready", "start", "allocating", "settled"]
Corruption = Literal["truncate", "empty", "garbage"]
PHASES: tuple[Phase, ...] = get_args(Phase)
MAX_FAULT_S = 120.0

_TIMED = {"stop", "restart", "fleet-restart", "cut", "split"}  # they last a while (then end)
DEFAULT_S = {"stop": 6.0, "restart": 3.0, "fleet-restart": 1.0, "cut": 6.0, "split": 6.0}


class FaultError(ValueError):
    """A fault that does not parse or makes no sense; the message names it."""


@dataclass(frozen=True)
class ProcessFault:
    """One fault: ``action`` on ``target`` once ``phase`` is reached, lasting ``seconds``
    (stop, cut, split: the fault; restart: time down), ``journal`` corrupted before a restart."""

    action: Action
    target: Target
    phase: Phase
    seconds: float = 0.0
    journal: Corruption | None = None

    def __post_init__(self) -> None:
        if self.action not in get_args(Action):
            raise FaultError(f"unknown action {self.action!r} (one of {', '.join(get_args(Action))})")
        if self.target not in get_args(Target):
            raise FaultError(f"unknown target {self.target!r} (one of {', '.join(get_args(Target))})")
        if self.phase not in PHASES:
            raise FaultError(f"unknown phase {self.phase!r} (one of {', '.join(PHASES)})")
        if not 0.0 <= self.seconds <= MAX_FAULT_S:
            raise FaultError(f"{self.action}: {self.seconds:g} s not in [0, {MAX_FAULT_S:g}]")
        if self.action in _TIMED and self.seconds <= 0:
            raise FaultError(f"{self.action} needs a duration > 0 (e.g. {self.action}:{self.target}@{self.phase}/"
                             f"{DEFAULT_S[self.action]:g})")
        if self.journal is not None:
            if self.journal not in get_args(Corruption):
                raise FaultError(f"unknown journal corruption {self.journal!r} "
                                 f"(one of {', '.join(get_args(Corruption))})")
            if self.action not in ("restart", "fleet-restart"):
                raise FaultError(f"{self.action}: only a restart reads a journal")
        if (self.target == "half") != (self.action == "split"):
            raise FaultError("split takes target 'half', and only split does")
        if self.action == "impostor" and self.phase != "ready":
            raise FaultError("impostor: starts before the order (phase 'ready')")

    @property
    def needs_netns(self) -> bool:
        return self.action in ("cut", "split")

    def __str__(self) -> str:
        text = f"{self.action}:{self.target}@{self.phase}"
        if self.action in _TIMED:
            text += f"/{self.seconds:g}"
        if self.journal is not None:
            text += f":{self.journal}"
        return text


def parse_fault(text: str) -> ProcessFault:
    """``ACTION:TARGET@PHASE[/SECONDS][:JOURNAL]`` (see the module docstring)."""
    item = text.strip()
    action, colon, rest = item.partition(":")
    target, at, rest = rest.partition("@")
    if not colon or not at:
        raise FaultError(f"fault {item!r}: expected ACTION:TARGET@PHASE[/SECONDS][:JOURNAL]")
    phase_part, _, journal = rest.partition(":")
    phase, slash, secs = phase_part.partition("/")
    try:
        seconds = float(secs) if slash else DEFAULT_S.get(action, 0.0)
    except ValueError:
        raise FaultError(f"fault {item!r}: {secs!r} is not a number of seconds") from None
    try:
        return ProcessFault(action.strip(), target.strip(), phase.strip(), seconds,  # type: ignore[arg-type]
                            journal.strip() or None)  # type: ignore[arg-type]
    except FaultError as exc:
        raise FaultError(f"fault {item!r}: {exc}") from None


def corrupt_journal(path: Path, how: Corruption, rng: random.Random) -> int:
    """Damage a journal file as a power cut or a bad disk would; returns its new size.

    ``truncate``: cut to a random point of its first half (a torn write); ``empty``: zero
    bytes; ``garbage``: as many random bytes as it had (at least 64).
    """
    data = path.read_bytes() if path.exists() else b""
    if how == "truncate":
        new = data[: rng.randint(1, max(1, len(data) // 2))] if data else b"{"
    elif how == "empty":
        new = b""
    else:
        new = bytes(rng.getrandbits(8) for _ in range(max(64, len(data))))
    path.write_bytes(new)
    return len(new)
