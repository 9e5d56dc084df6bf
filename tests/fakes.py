"""In-process fakes of the agent's seams: a clock, a robot driver, the bus and the network.

With them several :class:`tendernet.agent.runtime.agent.Agent` s negotiate in one thread,
in milliseconds, with no Zenoh session, no process and no sleep:

```python
clock = FakeClock()
net = FakeNetwork(drop=0.2, seed=1)            # seeded loss of each delivery
agent = Agent(fleet, "r1", clock=clock)
agent.open(bus=net.bus("r1"), driver=FakeDriver())
agent.step(0)                                   # never blocks: the queue is read with timeout 0
clock.advance(0.05)
```

* :class:`FakeClock`: a monotonic clock (callable) the test moves by hand.
* :class:`FakeDriver`: the :class:`~tendernet.agent.drivers.base.Driver` protocol; it records
  every command and completes one only when the test says so (``complete`` / ``reject``).
* :class:`FakeNetwork` / :class:`FakeBus`: the surface of :class:`~tendernet.protocol.bus.Bus`
  the agent uses.  A put is delivered at once to every open bus (the sender's own included,
  as in Zenoh) that subscribed to a key expression intersecting the key; a query is answered
  by every matching queryable; a liveliness token gives ``alive`` to every bus watching a
  matching pattern, and closing or :meth:`FakeBus.kill` ing its bus gives ``gone``.
"""

from __future__ import annotations

import functools
import queue
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tendernet.agent.drivers.base import Completion, DriverState
from tendernet.protocol.bus import BusEvent
from tendernet.protocol.errors import BusError

# --- key expressions ------------------------------------------------------------------


@functools.lru_cache(maxsize=4096)
def intersects(a: str, b: str) -> bool:
    """Whether two key expressions share a key: ``*`` is one chunk, ``**`` any number (also 0)."""
    return _chunks_meet(tuple(a.split("/")), tuple(b.split("/")))


def _chunks_meet(a: tuple[str, ...], b: tuple[str, ...]) -> bool:
    if not a or not b:
        rest = a or b
        return all(c == "**" for c in rest)
    if a[0] == "**":
        return _chunks_meet(a[1:], b) or _chunks_meet(a, b[1:])
    if b[0] == "**":
        return _chunks_meet(a, b[1:]) or _chunks_meet(a[1:], b)
    if a[0] == b[0] or "*" in (a[0], b[0]):
        return _chunks_meet(a[1:], b[1:])
    return False


# --- the clock ------------------------------------------------------------------------


class FakeClock:
    """A monotonic clock in seconds; ``clock()`` reads it, the test moves it."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = float(t)

    def __call__(self) -> float:
        return self.t

    def advance(self, dt: float) -> float:
        if dt < 0:
            raise ValueError(f"a monotonic clock does not go back ({dt})")
        self.t += dt
        return self.t

    def set(self, t: float) -> None:
        if t < self.t:
            raise ValueError(f"a monotonic clock does not go back ({self.t} -> {t})")
        self.t = float(t)


# --- the driver -----------------------------------------------------------------------


@dataclass(frozen=True)
class Command:
    """One call the executor made on the driver (a re-send is recorded again)."""

    action: str  # goto | pick | place
    cmd_id: str
    job_id: str
    x: float = 0.0
    y: float = 0.0
    pieces: int = 0


class FakeDriver:
    """A :class:`~tendernet.agent.drivers.base.Driver` that does nothing until told.

    ``commands`` lists every goto/pick/place in call order, ``cancels`` counts ``cancel()``;
    ``complete(cmd_id)`` reports a command finished (``arrived`` for a goto, ``done``
    otherwise, unless ``kind`` says), ``reject(cmd_id)`` reports it refused.  The completion
    goes through the callback given to :meth:`on_complete`, as a real driver's would.
    """

    def __init__(self, state: DriverState | None = None) -> None:
        self.commands: list[Command] = []
        self.cancels = 0
        self.completed: list[Completion] = []
        self._state = state
        self._callbacks: list[Callable[[Completion], None]] = []

    # the Driver protocol
    def goto(self, x: float, y: float, cmd_id: str, job_id: str = "") -> None:
        self.commands.append(Command("goto", cmd_id, job_id, x=x, y=y))

    def pick(self, pieces: int, cmd_id: str, job_id: str = "") -> None:
        self.commands.append(Command("pick", cmd_id, job_id, pieces=pieces))

    def place(self, pieces: int, cmd_id: str, job_id: str = "") -> None:
        self.commands.append(Command("place", cmd_id, job_id, pieces=pieces))

    def cancel(self) -> None:
        self.cancels += 1

    def state(self) -> DriverState | None:
        return self._state

    def on_complete(self, callback: Callable[[Completion], None]) -> None:
        self._callbacks.append(callback)

    # the test's side
    def set_state(self, x: float, y: float, mode: str = "idle", t: float = 0.0) -> None:
        self._state = DriverState(x, y, mode, t)  # type: ignore[arg-type]

    @property
    def last(self) -> Command:
        if not self.commands:
            raise AssertionError("the driver was given no command")
        return self.commands[-1]

    def sent(self, cmd_id: str) -> list[Command]:
        return [c for c in self.commands if c.cmd_id == cmd_id]

    def complete(self, cmd_id: str | None = None, kind: str | None = None, t: float = 0.0,
                 detail: str = "") -> Completion:
        """Report ``cmd_id`` (default: the last command) finished; returns the completion."""
        cmd_id = self.last.cmd_id if cmd_id is None else cmd_id
        sent = self.sent(cmd_id)
        if not sent:
            raise AssertionError(f"no command {cmd_id!r} was sent")
        if kind is None:
            kind = "arrived" if sent[0].action == "goto" else "done"
        done = Completion(cmd_id, kind, t, detail)  # type: ignore[arg-type]
        self.completed.append(done)
        for cb in self._callbacks:
            cb(done)
        return done

    def reject(self, cmd_id: str | None = None, detail: str = "rejected by the fake") -> Completion:
        return self.complete(cmd_id, "rejected", detail=detail)


# --- the bus and the network ------------------------------------------------------------


@dataclass
class _Sub:
    key: str
    callback: Callable[[str, bytes], None] | None


@dataclass
class FakeBus:
    """One peer's session on a :class:`FakeNetwork` (make it with ``network.bus(name)``)."""

    network: FakeNetwork
    name: str
    drop: float = 0.0  # outgoing loss, like Bus(drop=...)
    seed: int = 0
    events: queue.Queue[BusEvent] = field(default_factory=queue.Queue)
    sent: int = 0
    dropped: int = 0  # outgoing, by this bus's own fault injector
    lost: int = 0  # incoming, lost on the network (FakeNetwork.drop)
    overflow: int = 0  # incoming, dropped for a full queue (never: the fake's queue is unbounded)
    closed: bool = False
    subs: list[_Sub] = field(default_factory=list)
    served: dict[str, Callable[[], bytes]] = field(default_factory=dict)
    tokens: list[str] = field(default_factory=list)
    watching: list[str] = field(default_factory=list)
    puts: list[tuple[str, bytes]] = field(default_factory=list)  # what this bus sent (not dropped)
    blind: bool = False  # its liveliness view lost the others' tokens (FakeNetwork.heal); reopen() cures it
    reopened: int = 0
    pauses: int = 0  # pauses of its process past the lease, as Bus's pause watch counts them (the test says)
    last_pause_s: float = 0.0

    def __post_init__(self) -> None:
        self._rng = np.random.default_rng(self.seed)

    def _open(self) -> None:
        if self.closed:
            raise BusError("the bus is not open")

    # declarations
    def subscribe(self, key: str, callback: Callable[[str, bytes], None] | None = None) -> None:
        self._open()
        self.subs.append(_Sub(key, callback))

    def serve(self, key: str, answer: Callable[[], bytes]) -> None:
        self._open()
        self.served[key] = answer

    def declare_token(self, key: str) -> None:
        self._open()
        self.tokens.append(key)
        self.network._liveliness(key, "alive", self)

    def watch_liveliness(self, pattern: str) -> None:
        """``alive`` / ``gone`` for tokens under ``pattern``, the present ones first (history)."""
        self._open()
        self.watching.append(pattern)
        for key in self.network.live_tokens(pattern, self):
            self.events.put_nowait(BusEvent("alive", key))

    # traffic
    def put(self, key: str, payload: bytes) -> bool:
        self._open()
        self.sent += 1
        if self.drop and self._rng.random() < self.drop:
            self.dropped += 1
            return False
        self.puts.append((key, payload))
        self.network._deliver(key, payload, self)
        return True

    def query(self, selector: str, timeout_s: float = 1.0) -> list[tuple[str, bytes]]:
        self._open()
        return list(self.network._answers(selector, self))

    def query_async(self, selector: str, tag: str, timeout_s: float = 1.0) -> None:
        self._open()
        for key, payload in self.network._answers(selector, self):
            self.events.put_nowait(BusEvent("reply", key, payload, tag))
        self.events.put_nowait(BusEvent("reply_done", selector, b"", tag))

    def live_tokens(self, pattern: str, timeout_s: float = 1.0) -> list[str]:
        self._open()
        return self.network.live_tokens(pattern, self)

    def wake(self) -> None:
        self.events.put_nowait(BusEvent("wake", ""))

    def reopen(self) -> None:
        """A new session in place of this one, its declarations made again: to the others its
        tokens go and come back; its own liveliness view starts afresh (the present tokens,
        as history), so a blind view (see :meth:`FakeNetwork.heal`) is cured."""
        self._open()
        self.reopened += 1
        self.blind = False
        self.network._severed = {pair for pair in self.network._severed if self.name not in pair}  # new links
        kept = []
        while not self.events.empty():  # the old session's membership events describe lapsed links
            event = self.events.get_nowait()
            if event.kind not in ("alive", "gone"):
                kept.append(event)
        for event in kept:
            self.events.put_nowait(event)
        for kind in ("gone", "alive"):
            for key in self.tokens:
                self.network._liveliness(key, kind, self, skip=self)
        for pattern in self.watching:
            for key in self.network.live_tokens(pattern, self):
                self.events.put_nowait(BusEvent("alive", key))

    # lifetime
    def close(self) -> None:
        """Leave the network: every token this bus declared goes, with a ``gone`` to the watchers."""
        if self.closed:
            return
        self.closed = True
        tokens, self.tokens = self.tokens, []
        self.subs.clear()
        self.served.clear()
        self.watching.clear()
        for key in tokens:
            self.network._liveliness(key, "gone", self)

    def kill(self) -> None:
        """The process died: to the others exactly like a close (its lease ran out)."""
        self.close()

    def __enter__(self) -> FakeBus:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class FakeNetwork:
    """Connects FakeBuses in one process; ``drop`` loses each delivery with that probability (seeded).

    Deliveries are synchronous: a put lands in every receiving queue before ``put`` returns
    (a callback subscriber is called then), so a test runs in a single thread.  Queries and
    liveliness are never lost, like Zenoh's reliable declarations; only messages are.

    :meth:`partition` cuts the network into groups of buses (by name): nothing crosses
    between groups, and each side sees the other's tokens go, as when a link's lease runs
    out; :meth:`heal` joins them again and the tokens come back.  A peer frozen past its
    lease (SIGSTOP) is a partition of its one bus while its agent is not stepped.
    """

    def __init__(self, drop: float = 0.0, seed: int = 0) -> None:
        self.drop = drop
        self._rng = np.random.default_rng(seed)
        self.buses: list[FakeBus] = []
        self.delivered = 0
        self.lost = 0
        self._group: dict[str, int] = {}  # bus name -> its side of a partition (absent: side 0)
        self._severed: set[frozenset[str]] = set()  # pairs of buses whose link is dead (see sever)

    def bus(self, name: str = "", drop: float = 0.0, seed: int = 0) -> FakeBus:
        b = FakeBus(self, name or f"bus{len(self.buses)}", drop=drop, seed=seed)
        self.buses.append(b)
        return b

    def _open_buses(self) -> list[FakeBus]:
        return [b for b in self.buses if not b.closed]

    def _reach(self, a: FakeBus | None, b: FakeBus) -> bool:
        if a is not None and a is not b and frozenset((a.name, b.name)) in self._severed:
            return False
        return a is None or self._group.get(a.name, 0) == self._group.get(b.name, 0)

    def sever(self, a: str, b: str, noticed_by: set[str] | frozenset[str] = frozenset()) -> None:
        """The link between buses ``a`` and ``b`` dies while each keeps its other links: no
        message or query answer crosses it.  The buses in ``noticed_by`` see the other's tokens
        go (their side's lease ran out); the other keeps the token it had (Zenoh 1.10.2 after a
        healed split, partition-half: one side closed the link, the other kept it).  A
        :meth:`FakeBus.reopen` of either dials a new link."""
        self._severed.add(frozenset((a, b)))
        by_name = {x.name: x for x in self._open_buses()}
        for name in noticed_by:
            watcher, owner = by_name[name], by_name[b if name == a else a]
            for key in owner.tokens:
                if any(intersects(p, key) for p in watcher.watching):
                    watcher.events.put_nowait(BusEvent("gone", key))

    def partition(self, *groups: set[str]) -> None:
        """Cut the network: each group of bus names is a side; buses not named form side 0."""
        before = {b.name: self._group.get(b.name, 0) for b in self.buses}
        self._group = {name: k + 1 for k, group in enumerate(groups) for name in group}
        self._tokens_across(before, "gone")

    def heal(self, blind: set[str] | frozenset[str] = frozenset()) -> None:
        """Join the sides again; the tokens come back, except to the buses named in ``blind``.

        ``blind``: sessions whose liveliness view stays as the cut left it (every other
        token gone) although their links are back and messages flow both ways: what
        Zenoh 1.10.2 does, now and then, to a peer resumed after a freeze past its lease
        (it gets the DELETEs of its lapsed links after, or instead of, the new links'
        PUTs; a liveliness get misses the tokens too; docs/failure-model.md).
        """
        before = {b.name: self._group.get(b.name, 0) for b in self.buses}
        self._group = {}
        for b in self._open_buses():
            b.blind = b.blind or b.name in blind
        self._tokens_across(before, "alive", blind)

    def _tokens_across(self, before: dict[str, int], kind: str, blind: set[str] | frozenset[str] = frozenset()) -> None:
        """Tell each watcher about the tokens of buses whose side changed relative to its own."""
        for owner in self._open_buses():
            for watcher in self._open_buses():
                if owner is watcher or watcher.name in blind:
                    continue
                was = before.get(owner.name, 0) == before.get(watcher.name, 0)
                now = self._reach(owner, watcher)
                if was != now and (kind == "gone") == was:
                    for key in owner.tokens:
                        if any(intersects(p, key) for p in watcher.watching):
                            watcher.events.put_nowait(BusEvent(kind, key))  # type: ignore[arg-type]

    def _deliver(self, key: str, payload: bytes, sender: FakeBus | None = None) -> None:
        for b in self._open_buses():
            if not self._reach(sender, b):
                continue
            for sub in list(b.subs):
                if not intersects(sub.key, key):
                    continue
                if self.drop and self._rng.random() < self.drop:
                    self.lost += 1
                    b.lost += 1
                    continue
                self.delivered += 1
                if sub.callback is None:
                    b.events.put_nowait(BusEvent("msg", key, payload))
                else:
                    sub.callback(key, payload)

    def _answers(self, selector: str, asker: FakeBus | None = None) -> list[tuple[str, bytes]]:
        return [(key, answer()) for b in self._open_buses() if self._reach(asker, b)
                for key, answer in list(b.served.items()) if intersects(selector, key)]

    def _liveliness(self, key: str, kind: str, owner: FakeBus | None = None, skip: FakeBus | None = None) -> None:
        for b in self._open_buses():
            if b is skip or (b.blind and b is not owner):
                continue
            if self._reach(owner, b) and any(intersects(p, key) for p in b.watching):
                b.events.put_nowait(BusEvent(kind, key))  # type: ignore[arg-type]

    def live_tokens(self, pattern: str, asker: FakeBus | None = None) -> list[str]:
        return [key for b in self._open_buses() if self._reach(asker, b)
                and (asker is None or b is asker or not asker.blind) for key in b.tokens if intersects(pattern, key)]
