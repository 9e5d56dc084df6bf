"""Replays and duplicates change nothing: per-sender sequence numbers and a sliding window.

Every process stamps what it sends with :class:`Sequencer` (``Msg.seq``): numbers start
at the wall clock in nanoseconds when the process starts and go up by one per message,
so a restarted process continues above its previous life without remembering anything.
A receiver keeps, per sender, a :class:`ReplayWindow` of the highest number seen and of
the numbers seen within :data:`WINDOW` below it: a number seen before (a duplicate, a
replay) or older than the window is dropped.  Messages up to :data:`WINDOW` behind may
arrive out of order (the network or a fault injector reorders) and are still accepted.

What it protects against: the network or a relay delivering a message twice, and a
recorded message played back later (a stale Cancel after its job was re-awarded, an old
Award).  With the secured configuration only the sender's certificate can publish under
its key (protocol/keys.py), so nobody else can forge a fresh number; without it (the lab
default) anyone can forge anything and this is only a guard against accidents.

Unstamped messages (``seq == 0``, e.g. from a hand-written tool) are accepted, as
before; every tendernet process stamps what it sends.  If a sender's clock went back by
more than its downtime, its first messages after a restart would look old: a sender
that left (its liveliness token gone) and comes back is therefore re-admitted by
:meth:`ReplayWindow.restarted`.
"""

from __future__ import annotations

import itertools
import time
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import TypeVar

import msgspec

from tendernet.protocol.messages import Msg

WINDOW = 4096  # numbers below the highest seen that may still arrive (reordering tolerance)
MAX_SENDERS = 4096  # senders tracked; the least recently heard is forgotten beyond this

M = TypeVar("M", bound=Msg)


class Sequencer:
    """Stamps one process's outgoing messages with increasing sequence numbers."""

    def __init__(self, start_ns: int | None = None) -> None:
        self._n = itertools.count((time.time_ns() if start_ns is None else start_ns) + 1)

    def stamp(self, msg: M) -> M:
        return msgspec.structs.replace(msg, seq=next(self._n))


@dataclass
class _Seen:
    """One sender's window: the highest number seen and a bitmap of the ``window`` below it.

    Bit ``i`` of ``mask`` says number ``highest - i`` was seen: the anti-replay window of
    IPsec (RFC 4303, 3.4.3).  A window of 4096 numbers costs 512 bytes per sender, where a
    set of the numbers themselves grew to half a megabyte in a long shift.
    """

    highest: int
    mask: int = 1

    def has(self, seq: int, window: int) -> bool:
        i = self.highest - seq
        return 0 <= i < window and (self.mask >> i) & 1 == 1

    def add(self, seq: int, window: int) -> None:
        ahead = seq - self.highest
        if ahead >= window:  # (a new life numbers from its wall clock: never shift that far)
            self.mask, self.highest = 1, seq
        elif ahead > 0:
            self.mask = ((self.mask << ahead) | 1) & ((1 << window) - 1)
            self.highest = seq
        else:
            self.mask |= 1 << -ahead


@dataclass
class ReplayWindow:
    """Per-sender replay and duplicate filter (bounded in senders and in numbers kept)."""

    window: int = WINDOW
    max_senders: int = MAX_SENDERS
    dropped: int = 0
    _seen: OrderedDict[str, _Seen] = field(default_factory=OrderedDict)
    _readmit: set[str] = field(default_factory=set)

    def accept(self, sender: str, seq: int) -> bool:
        """True if ``seq`` from ``sender`` is new (and remember it); False for a replay."""
        if seq == 0:
            return True
        seen = self._seen.get(sender)
        if seen is not None and sender in self._readmit and not seen.has(seq, self.window):
            self._readmit.discard(sender)  # the new life's first message
            if seq <= seen.highest - self.window:
                seen = None  # numbered below the old life (its clock went back): a new window
        if seen is None:
            self._seen[sender] = _Seen(seq)
            self._seen.move_to_end(sender)
            while len(self._seen) > self.max_senders:
                self._seen.popitem(last=False)
            return True
        self._seen.move_to_end(sender)
        if seq <= seen.highest - self.window or seen.has(seq, self.window):
            self.dropped += 1
            return False
        seen.add(seq, self.window)
        return True

    def restarted(self, sender: str) -> None:
        """``sender`` left and came back: its next number starts a new window, whatever it is.

        Keeps the numbers already seen of the old life, so a replay of those is still a
        duplicate if the new life's numbers are above them (the normal case).
        """
        if sender in self._seen:
            self._readmit.add(sender)
