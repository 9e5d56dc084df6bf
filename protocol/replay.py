"""Replays and duplicates change nothing: per-process sequence numbers and a sliding window.

Every process stamps what it sends with :class:`Sequencer` (``Msg.seq``): numbers start
at the wall clock in nanoseconds when the process starts and go up by one per message,
so a restarted process continues above its previous life without remembering anything.
A receiver keeps, per sending process, a window (:class:`_Seen`) of the highest number
seen and of the numbers seen within :data:`WINDOW` below it: a number seen before (a
duplicate, a replay) or older than the window is dropped.  Messages up to :data:`WINDOW`
behind may arrive out of order (the network or a fault injector reorders) and are still
accepted.

What it protects against: the network or a relay delivering a message twice, and a
recorded message played back later (a stale Cancel after its job was re-awarded, an old
Award).  With the secured configuration only the sender's certificate can publish under
its key (protocol/keys.py), so nobody else can forge a fresh number; without it (the lab
default) anyone can forge anything and this is only a guard against accidents.

Windows are per (sender, process), not per sender: a principal may run several processes
at once (two ``tendernet order`` submitting as client ``feeder``), each numbering from
its own start, so a later process's numbers lie far above an earlier one's and a single
window per sender dropped all of the earlier one's messages as old.  The process is what
a message's ``msg_id`` says before its last ``.`` (:func:`process_of`): every tendernet
sender names its messages ``<name>.<life>.<n>`` (agents: ``<robot>.<boot ms>.<n>``,
runtime/agent.py; feeders and other clients: ``<client>.<pid>.<n>``, runtime/feeder.py).
A replay is the captured message itself, with its ``msg_id``, so it meets its own
process's window.  An id without a ``.`` (a hand-written tool) has process ``""``: one
window for all such messages of that sender, as before.

Bounds (memory, measured with tracemalloc: a full window costs about 900 bytes, its
``WINDOW / 8`` = 512-byte bitmap with its key, table entry and objects; a window of a
process that sent few messages about 280, the bitmap only as wide as the numbers seen):

* :data:`WINDOW` = 4096 numbers per window (the reordering tolerance).
* Known principals (the fleet file's robots and the clients it declares, given at
  construction: :attr:`ReplayWindow.known`) have a table of their own that names outside
  the set never touch, so a flood of invented senders cannot push a robot's window out
  and make its recorded traffic new again (finding 5).  Each keeps its
  :data:`MAX_PROCESSES` = 8 most recently heard processes; when one is forgotten, the
  highest number it had seen becomes the principal's *floor*, and a process not in the
  table numbered at or below the floor is dropped (a replay of a forgotten life; a new
  life numbers from its later clock, above it; a live process forgotten because eight
  others spoke since is heard again if its numbers are above the floor, which they are
  unless a process started after it was also forgotten).  At most ``len(known) * 8``
  windows: about 7 KiB per principal, 90 KiB for 12 principals, 15 MiB at the fleet
  file's limits (1000 robots and 1000 clients).
* Every other name has one table of :data:`MAX_SENDERS` = 4096 (sender, process)
  windows, least recently heard forgotten first (at most about 4 MiB, about 1 MiB for a
  flood of one message per name).  Its eviction only ever removes unknown names' windows.
* A number beyond the receiver's wall clock plus :data:`MAX_AHEAD_NS` = 10 minutes is
  refused (counted in :attr:`ReplayWindow.ahead`, not recorded in any window).  Numbers
  are a wall-clock start plus a count of messages, so an honest sender's never exceed
  its own clock; one numbered 2^63-1 made every later message of its sender "old" until
  it restarted (finding 6).  The 10 minutes are the clock skew between hosts the fleet
  tolerates (NTP keeps them within milliseconds; a host whose clock runs more than 10
  minutes ahead is not heard until fixed).  What remains: a forger able to publish under
  a principal's key (only without [tls], where it can forge anything anyway) can still
  number a message up to 10 minutes ahead within that principal's live process, or fill
  its 8 process slots with invented processes so numbered (raising its floor), and so
  silence the process; with [tls] only the principal itself can publish there.

Unstamped messages (``seq == 0``, e.g. from a hand-written tool) are accepted without
any window, as before; every tendernet process stamps what it sends on the keys the
intake reads, so a recorded tendernet message is never unstamped.  If a sender's clock
went back by more than its downtime, its first life after a restart would be numbered
below the floor: a sender that left (its liveliness token gone) and comes back is
therefore re-admitted by :meth:`ReplayWindow.restarted` (its next new process, whatever
its numbers; for ``""`` ids its next number, as before).  A process named in an id is one
life, so a number below that process's own window stays a replay after a restart.
"""

from __future__ import annotations

import itertools
import time
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, TypeVar

import msgspec

from tendernet.protocol.messages import Msg

WINDOW = 4096  # numbers below the highest seen that may still arrive (reordering tolerance)
MAX_SENDERS = 4096  # (sender, process) windows of unknown names; the least recently heard is forgotten beyond this
MAX_PROCESSES = 8  # processes kept per known principal; the least recently heard is forgotten beyond this
MAX_AHEAD_NS = 10 * 60 * 10**9  # how far a number may lie beyond the receiver's wall clock (clock skew allowed)

M = TypeVar("M", bound=Msg)

# What check() says of a message: accepted (new, or unstamped: no window), or why not
Verdict = Literal["new", "unstamped", "duplicate", "old", "ahead"]
ACCEPTED: frozenset[Verdict] = frozenset({"new", "unstamped"})


def process_of(msg_id: str) -> str:
    """The sending process a message id names: what comes before its last ``.`` ("" if none)."""
    return msg_id.rpartition(".")[0]


class Sequencer:
    """Stamps one process's outgoing messages with increasing sequence numbers."""

    def __init__(self, start_ns: int | None = None) -> None:
        self._n = itertools.count((time.time_ns() if start_ns is None else start_ns) + 1)

    def stamp(self, msg: M) -> M:
        return msgspec.structs.replace(msg, seq=next(self._n))


@dataclass
class _Seen:
    """One process's window: the highest number seen and a bitmap of the ``window`` below it.

    Bit ``i`` of ``mask`` says number ``highest - i`` was seen: the anti-replay window of
    IPsec (RFC 4303, 3.4.3).  A window of 4096 numbers costs 512 bytes per process, where a
    set of the numbers themselves grew to half a megabyte in a long shift.
    """

    highest: int
    mask: int = 1

    def has(self, seq: int, window: int) -> bool:
        i = self.highest - seq
        return 0 <= i < window and (self.mask >> i) & 1 == 1

    def add(self, seq: int, window: int) -> None:
        ahead = seq - self.highest
        if ahead >= window:  # (never shift that far: a fresh bitmap)
            self.mask, self.highest = 1, seq
        elif ahead > 0:
            self.mask = ((self.mask << ahead) | 1) & ((1 << window) - 1)
            self.highest = seq
        else:
            self.mask |= 1 << -ahead


@dataclass
class _Principal:
    """A known principal's windows, per process (at most ``max_processes``), and its floor:
    the highest number of a process it forgot (a process not in ``procs`` must be above it)."""

    procs: OrderedDict[str, _Seen] = field(default_factory=OrderedDict)
    floor: int = 0


@dataclass
class ReplayWindow:
    """Per-(sender, process) replay and duplicate filter; bounded (see the module's docstring).

    ``known``: the principals whose windows names outside it can never evict (the fleet
    file's robots and declared clients); ``clock_ns``: the receiver's wall clock in ns.
    """

    window: int = WINDOW
    max_senders: int = MAX_SENDERS
    dropped: int = 0  # duplicates, replays and numbers older than their window
    known: frozenset[str] = frozenset()
    max_processes: int = MAX_PROCESSES
    max_ahead_ns: int = MAX_AHEAD_NS
    clock_ns: Callable[[], int] = time.time_ns
    ahead: int = 0  # refused: numbered beyond clock_ns() + max_ahead_ns (never recorded)
    _seen: OrderedDict[str, _Seen] = field(default_factory=OrderedDict)  # unknown names: key -> window
    _known: dict[str, _Principal] = field(default_factory=dict)  # known principals (created when first heard)
    _readmit: set[str] = field(default_factory=set)

    def accept(self, sender: str, seq: int, process: str = "") -> bool:
        """True if ``seq`` from ``sender``'s ``process`` is new (and remember it); False for a
        replay, a duplicate, a number older than the window or beyond the clock."""
        return self.check(sender, seq, process) in ACCEPTED

    def check(self, sender: str, seq: int, process: str = "") -> Verdict:
        """What :meth:`accept` decides, and why (counted in :attr:`dropped` or :attr:`ahead`)."""
        if seq == 0:
            return "unstamped"
        if seq > self.clock_ns() + self.max_ahead_ns:
            self.ahead += 1
            return "ahead"
        if sender in self.known:
            principal = self._known.get(sender)
            if principal is None:
                principal = self._known[sender] = _Principal()
            verdict = self._judge(principal.procs, process, sender, seq, process, principal.floor)
            while len(principal.procs) > self.max_processes:
                _, gone = principal.procs.popitem(last=False)
                principal.floor = max(principal.floor, gone.highest)
        else:
            key = f"{sender}/{process}" if process else sender  # ('/' is in no Id: unambiguous)
            verdict = self._judge(self._seen, key, sender, seq, process, 0)
            while len(self._seen) > self.max_senders:
                self._seen.popitem(last=False)
        if verdict != "new":
            self.dropped += 1
        return verdict

    def _judge(self, table: OrderedDict[str, _Seen], key: str, sender: str, seq: int, process: str,
               floor: int) -> Verdict:
        readmit = sender in self._readmit
        seen = table.get(key)
        if seen is not None:
            table.move_to_end(key)
            if seen.has(seq, self.window):
                return "duplicate"
            if seq > seen.highest - self.window:
                self._readmit.discard(sender)
                seen.add(seq, self.window)
                return "new"
            # Older than the window.  A new life of a sender that rejoined, if it has no
            # process of its own ("" ids); a process named in its id is one life, so a
            # number below its window is a replay whatever restarted() said.
            if not (readmit and not process):
                return "old"
        elif seq <= floor and not readmit:
            return "old"  # a process forgotten, numbered as only it could have been
        self._readmit.discard(sender)  # the new life's first message
        table[key] = _Seen(seq)
        table.move_to_end(key)
        return "new"

    def restarted(self, sender: str) -> None:
        """``sender`` left and came back: its next number starts a new window, whatever it is.

        Keeps the windows of the old life, so a replay of its messages is still a duplicate
        (its own process's window, or the floor if that was forgotten).
        """
        prefix = f"{sender}/"
        if sender in self._known or sender in self._seen or any(k.startswith(prefix) for k in self._seen):
            self._readmit.add(sender)
