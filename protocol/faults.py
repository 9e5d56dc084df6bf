"""Message faults on outgoing puts: drop, delay, duplicate, reorder, seeded, per message kind.

The spec is a short string (``tendernet agent --faults SPEC``, or the environment
variable :data:`ENV`), parsed once into a frozen :class:`MessageFaults`::

    delay=0.05~0.02@award,confirm; dup=0.2; reorder=0.3/0.1@bid; drop=0.1@cfp

* ``drop=P``: each message is lost with probability P;
* ``delay=S[~J]``: each message leaves S seconds late, plus a uniform [0, J) jitter;
* ``dup=P[/S]``: with probability P a second copy follows, up to S seconds later (default 0.02);
* ``reorder=P[/S]``: with probability P a message is held back S seconds (default 0.05),
  so the ones sent after it overtake it;
* ``@k1,k2``: only messages of these kinds (the wire's tags: ``cfp``, ``bid``, ``award``,
  ...; ``*`` or nothing: every kind).  A later item for a kind overrides an earlier one
  of the same fault.  Durations take an ``ms`` suffix (``50ms``).

It lives in ``protocol/`` because the bus applies it (``protocol.bus`` may import only
``protocol``); it imports no Zenoh.  :meth:`MessageFaults.decide` is pure (the random
generator passed in): the delays at which copies of one message leave (empty: dropped).
A delayed copy waits in a :class:`DelayLine`, a bounded timer heap serviced by one
thread, so neither the agent's loop nor a Zenoh callback ever sleeps (ZENOH.md pitfall 2).
"""

from __future__ import annotations

import heapq
import itertools
import logging
import math
import random
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, cast

from tendernet.protocol.errors import TendernetError
from tendernet.protocol.messages import Msg, kind_of

__all__ = ["ENV", "KINDS", "DelayLine", "FaultSpecError", "MessageFaults", "Rule", "parse_faults"]

log = logging.getLogger("tendernet.faults")

ENV = "TENDERNET_FAULTS"  # the spec, for a process whose Bus is built without one
MAX_DELAY_S = 10.0  # a larger delay is a partition, not a slow message
MAX_PENDING = 10_000  # delayed copies waiting at once; beyond, a copy is dropped (and counted)
DEFAULT_DUP_S = 0.02
DEFAULT_REORDER_S = 0.05
# every message type is tagged with its kind's name (messages.py: tag="caps", ...); msgspec types a tag str | int | None
KINDS: frozenset[str] = cast("frozenset[str]", frozenset(c.__struct_config__.tag for c in Msg.__subclasses__()))

Fault = Literal["drop", "delay", "dup", "reorder"]
FAULTS: tuple[Fault, ...] = ("drop", "delay", "dup", "reorder")


class FaultSpecError(TendernetError, ValueError):
    """A fault spec that does not parse; the message names the item."""


@dataclass(frozen=True)
class Rule:
    """One item of a spec: ``fault`` with probability ``p`` (drop, dup, reorder) or always (delay),
    ``seconds`` (the delay, the duplicate's gap, the hold-back), ``jitter`` (delay only),
    for ``kinds`` (None: every kind)."""

    fault: Fault
    p: float = 1.0
    seconds: float = 0.0
    jitter: float = 0.0
    kinds: frozenset[str] | None = None

    def __post_init__(self) -> None:
        if self.fault not in FAULTS:
            raise FaultSpecError(f"unknown fault {self.fault!r} (one of {', '.join(FAULTS)})")
        if not 0.0 <= self.p <= 1.0:
            raise FaultSpecError(f"{self.fault}: probability {self.p:g} not in [0, 1]")
        for name, value in (("seconds", self.seconds), ("jitter", self.jitter)):
            if not (math.isfinite(value) and 0.0 <= value <= MAX_DELAY_S):
                raise FaultSpecError(f"{self.fault}: {name} {value:g} not in [0, {MAX_DELAY_S:g}] s")
        if self.kinds is not None and not self.kinds <= KINDS:
            raise FaultSpecError(f"{self.fault}: unknown message kind {', '.join(sorted(self.kinds - KINDS))} "
                                 f"(kinds: {', '.join(sorted(KINDS))})")

    def applies(self, kind: str) -> bool:
        return self.kinds is None or kind in self.kinds


@dataclass(frozen=True)
class MessageFaults:
    """A parsed spec: the rules, in order (see the module docstring)."""

    rules: tuple[Rule, ...] = ()
    spec: str = ""  # the text it was parsed from (for logs and replay commands)
    _by_kind: dict = field(default_factory=dict, compare=False, repr=False)  # kind -> effective rules (cache)

    def __bool__(self) -> bool:
        return bool(self.rules)

    def effective(self, kind: str) -> dict[Fault, Rule]:
        """fault -> the rule that governs messages of ``kind`` (the last matching one)."""
        got = self._by_kind.get(kind)
        if got is None:
            got = {r.fault: r for r in self.rules if r.applies(kind)}
            if len(self._by_kind) < 64:  # kinds are the wire's tags, plus "?" for garbage
                self._by_kind[kind] = got
        return got

    def decide(self, kind: str, rng: random.Random) -> list[float]:
        """The delays (s, >= 0) at which copies of one message of ``kind`` leave; [] = dropped."""
        rules = self.effective(kind)
        if not rules:
            return [0.0]
        drop = rules.get("drop")
        if drop is not None and rng.random() < drop.p:
            return []
        base = 0.0
        delay = rules.get("delay")
        if delay is not None:
            base = delay.seconds + (rng.random() * delay.jitter if delay.jitter else 0.0)
        first = base
        reorder = rules.get("reorder")
        if reorder is not None and rng.random() < reorder.p:
            first = base + reorder.seconds  # held back: what is sent next overtakes it
        out = [first]
        dup = rules.get("dup")
        if dup is not None and rng.random() < dup.p:
            out.append(base + rng.random() * dup.seconds)
        return out

    def decide_payload(self, payload: bytes, rng: random.Random) -> list[float]:
        kind, _sender = kind_of(payload)  # never raises; "?" for what is not a message
        return self.decide(kind, rng)


def _seconds(text: str, item: str) -> float:
    text = text.strip()
    scale = 1.0
    if text.endswith("ms"):
        text, scale = text[:-2], 1e-3
    elif text.endswith("s"):
        text = text[:-1]
    try:
        value = float(text) * scale
    except ValueError:
        raise FaultSpecError(f"fault {item!r}: {text!r} is not a duration") from None
    return value


def _probability(text: str, item: str) -> float:
    try:
        return float(text)
    except ValueError:
        raise FaultSpecError(f"fault {item!r}: {text!r} is not a probability") from None


def parse_faults(spec: str) -> MessageFaults:
    """Parse a spec (see the module docstring); :class:`FaultSpecError` names the bad item."""
    rules = []
    for raw in spec.replace("\n", ";").split(";"):
        item = raw.strip()
        if not item:
            continue
        name, eq, rest = item.partition("=")
        name = name.strip()
        if not eq or not rest.strip():
            raise FaultSpecError(f"fault {item!r}: expected NAME=VALUE[@kinds] (NAME: {', '.join(FAULTS)})")
        value, at, kinds_text = rest.partition("@")
        kinds: frozenset[str] | None = None
        if at:
            names = frozenset(k.strip() for k in kinds_text.split(",") if k.strip())
            if not names:
                raise FaultSpecError(f"fault {item!r}: no message kind after '@'")
            kinds = None if "*" in names else names
        value = value.strip()
        if name == "drop":
            rule = Rule("drop", p=_probability(value, item), kinds=kinds)
        elif name == "delay":
            s, _, j = value.partition("~")
            rule = Rule("delay", seconds=_seconds(s, item), jitter=_seconds(j, item) if j else 0.0, kinds=kinds)
        elif name in ("dup", "reorder"):
            p, _, s = value.partition("/")
            default = DEFAULT_DUP_S if name == "dup" else DEFAULT_REORDER_S
            rule = Rule(name, p=_probability(p, item), seconds=_seconds(s, item) if s else default,  # type: ignore[arg-type]
                        kinds=kinds)
        else:
            raise FaultSpecError(f"fault {item!r}: unknown fault {name!r} (one of {', '.join(FAULTS)})")
        rules.append(rule)
    return MessageFaults(tuple(rules), spec.strip())


# --- the delay line ------------------------------------------------------------------------


class DelayLine:
    """Messages to send later: a bounded heap of (due, key, payload), serviced by one thread.

    ``push`` never blocks (a full heap drops the copy and counts it in :attr:`overflow`);
    the thread sends each copy through ``send(key, payload)`` when it is due.  With
    ``thread=False`` nothing runs by itself: a test calls :meth:`pop_due` with a fake clock.
    """

    def __init__(self, send: Callable[[str, bytes], None], clock: Callable[[], float] = time.monotonic,
                 max_pending: int = MAX_PENDING, thread: bool = True) -> None:
        self._send = send
        self._clock = clock
        self.max_pending = max_pending
        self._heap: list[tuple[float, int, str, bytes]] = []
        self._seq = itertools.count()  # equal due times leave in push order
        self._cv = threading.Condition()
        self._closed = False
        self.overflow = 0
        self.sent = 0
        self.failed = 0
        self._thread: threading.Thread | None = None
        if thread:
            self._thread = threading.Thread(target=self._run, name="tendernet-delay-line", daemon=True)
            self._thread.start()

    def __len__(self) -> int:
        with self._cv:
            return len(self._heap)

    def push(self, delay_s: float, key: str, payload: bytes) -> bool:
        """Queue one copy to leave ``delay_s`` from now; False if the line is full or closed."""
        with self._cv:
            if self._closed or len(self._heap) >= self.max_pending:
                self.overflow += 1
                return False
            heapq.heappush(self._heap, (self._clock() + delay_s, next(self._seq), key, payload))
            self._cv.notify()
        return True

    def pop_due(self, now: float) -> list[tuple[str, bytes]]:
        """Take every copy due at ``now``, earliest first (what the thread sends)."""
        out = []
        with self._cv:
            while self._heap and self._heap[0][0] <= now:
                _due, _n, key, payload = heapq.heappop(self._heap)
                out.append((key, payload))
        return out

    def next_due(self) -> float | None:
        with self._cv:
            return self._heap[0][0] if self._heap else None

    def _run(self) -> None:
        while True:
            with self._cv:
                while not self._closed and (not self._heap or self._heap[0][0] > self._clock()):
                    wait = None if not self._heap else max(0.0, self._heap[0][0] - self._clock())
                    self._cv.wait(timeout=wait if wait is None else min(wait, 0.5))
                if self._closed:
                    return
            for key, payload in self.pop_due(self._clock()):
                try:
                    self._send(key, payload)
                    self.sent += 1
                except Exception:  # the session closing under us, say: a lost message
                    self.failed += 1
                    if self.failed == 1:
                        log.exception("a delayed message could not be sent (counted, logged once)")

    def close(self) -> int:
        """Stop the thread; copies still waiting are discarded (returned: how many), like loss."""
        with self._cv:
            self._closed = True
            left = len(self._heap)
            self._heap.clear()
            self._cv.notify_all()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        return left
