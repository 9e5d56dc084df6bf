"""The one module that owns a Zenoh session: the bus every tendernet process talks on.

It lives in ``protocol/`` because the peer settings are part of the wire: peer mode,
multicast scouting off, the connect retry, the lease and the shared-memory workaround
(ZENOH.md pitfalls 5 and 7) must be the same on every process, like
``PROTOCOL_VERSION``.  It is the only module of ``protocol/`` that imports zenoh, and no
other module of ``protocol/`` imports it.

Callbacks only enqueue or hand on (pitfall 2: a slow callback stalls the whole link);
the owner's single thread takes :class:`BusEvent` s off :attr:`Bus.events`.  The queue
is bounded for messages (a flood is dropped and counted, like loss on the network, which
the protocol tolerates) but never drops membership events.  The session is always
closed, also on errors (pitfall 1: a live subscriber at exit hangs the process).  Fault
injection lives here too: with ``drop`` > 0 each outgoing message is dropped with that
probability, from a seeded generator, so chaos runs are repeatable; a
:class:`~tendernet.protocol.faults.MessageFaults` spec (given, or read from the
environment variable ``TENDERNET_FAULTS``) also delays, duplicates, reorders or drops
messages per kind, the delayed copies leaving from one timer thread
(:class:`~tendernet.protocol.faults.DelayLine`), never from the caller's.  Every Zenoh
failure a user can cause (a bad endpoint, a port in use, an unreadable Zenoh config)
is a :class:`BusError` with a one-line message.
"""

from __future__ import annotations

import contextlib
import json
import logging
import os
import queue
import random
import re
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np
import zenoh

from tendernet.protocol.errors import BusError
from tendernet.protocol.faults import ENV as FAULTS_ENV
from tendernet.protocol.faults import DelayLine, FaultSpecError, MessageFaults, parse_faults

__all__ = ["Bus", "BusError", "BusEvent", "BusEventKind", "BusLike", "peer_config", "peer_settings"]

log = logging.getLogger("tendernet.bus")

BusEventKind = Literal["msg", "alive", "gone", "wake", "reply", "reply_done"]
MAX_QUEUED_MESSAGES = 20_000  # beyond this, incoming messages are dropped (and counted)
PAUSE_TICK_S = 0.1  # how often the pause watch looks at the clock
REOPEN_TRIES, REOPEN_WAIT_S = 5, 0.2  # a reopened session that cannot open at once is tried again (blocking)


@dataclass(frozen=True)
class BusEvent:
    """What the owner's loop takes off the queue.

    ``msg``: a sample on a subscribed key; ``alive`` / ``gone``: a liveliness token
    appeared or vanished; ``wake``: someone asked the loop to run (a driver completion);
    ``reply`` / ``reply_done``: one answer to, and the end of, a :meth:`Bus.query_async`
    whose ``tag`` they carry.
    """

    kind: BusEventKind
    key: str
    payload: bytes = b""
    tag: str = ""


@runtime_checkable
class BusLike(Protocol):
    """What an agent, a driver or a client needs of a bus: :class:`Bus`, or a test's fake
    (tests/fakes.py ``FakeBus``; both are checked against this by mypy and a unit test)."""

    events: queue.Queue[BusEvent]
    sent: int  # messages put
    dropped: int  # outgoing, by the fault injector
    overflow: int  # incoming, dropped because the queue was full
    pauses: int  # pauses of this process past its lease (the pause watch)
    last_pause_s: float

    def subscribe(self, key: str, callback: Callable[[str, bytes], None] | None = None) -> None: ...
    def serve(self, key: str, answer: Callable[[], bytes]) -> None: ...
    def declare_token(self, key: str) -> None: ...
    def watch_liveliness(self, pattern: str) -> None: ...
    def put(self, key: str, payload: bytes) -> bool: ...
    def query(self, selector: str, timeout_s: float = 1.0) -> list[tuple[str, bytes]]: ...
    def query_async(self, selector: str, tag: str, timeout_s: float = 1.0) -> None: ...
    def live_tokens(self, pattern: str, timeout_s: float = 1.0) -> list[str]: ...
    def wake(self) -> None: ...
    def reopen(self) -> None: ...
    def close(self) -> None: ...


def _one_line(exc: BaseException) -> str:
    """Zenoh's message without its Rust source locations, on one line."""
    text = re.sub(r"\s+at \S+\.rs:\d+\.?", "", " ".join(str(exc).split()))
    return text[:300] or type(exc).__name__


def peer_settings(listen: list[str], connect: list[str], lease_ms: int = 2000) -> dict[str, object]:
    """Zenoh config path -> value every tendernet peer writes over its base config (pure: no session)."""
    return {
        "mode": "peer",
        "scouting/multicast/enabled": False,  # ZENOH.md, pitfall 5
        "listen/endpoints": list(listen),
        "connect/endpoints": list(connect),
        "connect/retry": {"period_init_ms": 100, "period_max_ms": 1000, "period_increase_factor": 2},
        "transport/link/tx/lease": lease_ms,
        # No shared memory (issue 10): its 16 MiB pool, mapped by every process, was a third of
        # each agent's resident memory (113 -> 73 MiB at 10 agents x 200 tasks, latency and
        # time unchanged: loopback TCP copies a 30 kB call for bids in microseconds), and a
        # stalled receiver makes SHM queries drop silently (ZENOH.md, pitfall 7)
        "transport/shared_memory/enabled": False,
    }


def peer_config(listen: list[str], connect: list[str], lease_ms: int = 2000, base_file: str = "",
                secure: dict[str, object] | None = None) -> zenoh.Config:
    """A peer-mode config: explicit endpoints, multicast scouting off (ZENOH.md, pitfall 5).

    ``base_file`` is a full Zenoh JSON5 config; the settings above are written over it,
    so every process of a fleet agrees on them.  ``secure``: a secured fleet's TLS and
    access-control settings for this process (``protocol.security.zenoh_security``),
    written last; their files are checked here, so a missing certificate is one line.
    """
    try:
        cfg = zenoh.Config.from_file(base_file) if base_file else zenoh.Config()
    except Exception as exc:  # zenoh raises ZError (or OSError) for a missing or malformed file
        raise BusError(f"Zenoh config {base_file}: unreadable ({_one_line(exc)})") from None
    for what, path in _files_of(secure or {}):
        try:
            with open(path, "rb"):
                pass
        except OSError as exc:
            raise BusError(f"TLS {what} {path}: {exc.strerror} (see `tendernet certs check`)") from None
    settings = {**peer_settings(listen, connect, lease_ms), **(secure or {})}
    try:
        for path, value in settings.items():
            cfg.insert_json5(path, json.dumps(value))
    except Exception as exc:
        raise BusError(f"Zenoh refused the peer settings ({_one_line(exc)}); endpoints: "
                       f"listen {listen}, connect {connect}") from None
    return cfg


def _files_of(secure: dict[str, object]) -> list[tuple[str, str]]:
    tls = secure.get("transport/link/tls")
    if not isinstance(tls, dict):
        return []
    names = {"root_ca_certificate": "CA certificate", "connect_certificate": "certificate",
             "connect_private_key": "private key"}
    return [(what, str(tls[k])) for k, what in names.items() if k in tls]


class Bus:
    """A Zenoh peer session feeding one event queue; use as a context manager."""

    def __init__(self, config: zenoh.Config, drop: float = 0.0, seed: int = 0,
                 max_queued: int = MAX_QUEUED_MESSAGES, faults: MessageFaults | str | None = None,
                 pause_s: float | None = None) -> None:
        """``faults``: message faults beyond ``drop`` (a spec or its text); None: the
        environment's ``TENDERNET_FAULTS``, if set.  ``pause_s``: watch for pauses of this
        process longer than this (its lease): each one counts in :attr:`pauses`."""
        self._config = config
        if faults is None:
            faults = os.environ.get(FAULTS_ENV, "")
        try:
            self.faults = parse_faults(faults) if isinstance(faults, str) else faults
        except FaultSpecError as exc:
            raise BusError(f"{FAULTS_ENV}: {exc}") from None  # only a text can fail to parse
        self._fault_rng = random.Random(f"tendernet-faults/{seed}")  # apart from drop's, which stays as it was
        if self.faults:
            log.info("message faults on what this process sends: %s", self.faults.spec)
        self._delay_line: DelayLine | None = None
        self.events: queue.Queue[BusEvent] = queue.Queue()
        self.drop = drop
        self.max_queued = max_queued
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self._keep: list[object] = []  # declared entities live as long as the session
        self.session: zenoh.Session | None = None
        self.sent = 0
        self.dropped = 0  # outgoing, by the fault injector
        self.overflow = 0  # incoming, dropped because the queue was full
        self.delayed = 0  # outgoing copies sent late by the fault spec (delay, reorder, duplicate)
        self.duplicated = 0  # extra copies the fault spec sent
        # Each declaration as a function of the session, so that reopen() can make them all
        # again on a new one; callbacks of an older session (generation) enqueue nothing.
        self._declared: list[Callable[[zenoh.Session, int], object]] = []
        self._gen = 0
        self.reopened = 0
        # pauses of the whole process (SIGSTOP, a stalled computer) longer than pause_s, seen
        # by a thread that only sleeps: the agent's loop may be slow, this thread is not
        self.pause_s = pause_s
        self.pauses = 0
        self.last_pause_s = 0.0
        self._stop_watch = threading.Event()
        self._watch: threading.Thread | None = None

    # --- lifetime ---------------------------------------------------------------------

    def __enter__(self) -> Bus:
        return self.open()

    def open(self) -> Bus:
        try:
            self.session = zenoh.open(self._config)
        except Exception as exc:  # ZError: port in use, unreachable endpoint with exit_on_failure, ...
            raise BusError(f"cannot open the Zenoh session ({_one_line(exc)})") from None
        if self.pause_s is not None and self._watch is None:
            self._watch = threading.Thread(target=self._watch_pauses, name="tendernet-pause-watch", daemon=True)
            self._watch.start()
        return self

    def _watch_pauses(self) -> None:
        """Count pauses of this process longer than :attr:`pause_s` (then wake the owner).

        Every thread of a stopped process stops; this one only sleeps, so when it wakes
        much later than it asked, the process did not run meanwhile, Zenoh's threads
        neither: its peers have closed its links for want of keep-alives."""
        assert self.pause_s is not None
        last = time.monotonic()
        while not self._stop_watch.wait(PAUSE_TICK_S):
            now = time.monotonic()
            if now - last > self.pause_s:
                self.last_pause_s = now - last
                self.pauses += 1
                self.wake()
            last = now

    def reopen(self) -> None:
        """Close the session and open a new one with every declaration made again.

        What a process resumed after a pause past its lease needs: Zenoh 1.10.2 sometimes
        gives such a session the DELETEs of its lapsed links after (or instead of) the PUTs
        of the new ones, and a liveliness get misses the tokens as well, so it believes
        live peers gone for good (docs/failure-model.md).  A new session is a
        new peer to the others, with fresh links and declarations.  Membership events the
        old session queued are dropped (they describe links that are gone); its messages
        are kept.  Raises BusError if the new session cannot be opened.
        """
        with self._lock:
            self._gen += 1
            old, self.session = self.session, None
        if old is not None:
            for entity in reversed(self._keep):
                with contextlib.suppress(Exception):
                    entity.undeclare()  # type: ignore[attr-defined]
            self._keep.clear()
            with contextlib.suppress(Exception):
                old.close()
        kept: list[BusEvent] = []
        while True:
            try:
                event = self.events.get_nowait()
            except queue.Empty:
                break
            if event.kind not in ("alive", "gone"):
                kept.append(event)
        for event in kept:
            self.events.put_nowait(event)
        for attempt in range(REOPEN_TRIES):  # the old listener's port may take a moment to be free
            try:
                self.open()
                break
            except BusError:
                if attempt + 1 == REOPEN_TRIES:
                    raise
                time.sleep(REOPEN_WAIT_S)
        self.reopened += 1
        for declare in self._declared:
            self._keep.append(declare(self._s, self._gen))

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        self._stop_watch.set()
        if self._delay_line is not None:  # first: it sends on the session
            left = self._delay_line.close()
            self._delay_line = None
            log.info("message faults: %d sent, %d dropped, %d copies delayed, %d duplicated, %d still delayed "
                     "at close", self.sent, self.dropped, self.delayed, self.duplicated, left)
        if self.session is not None:
            for entity in reversed(self._keep):
                with contextlib.suppress(Exception):  # best effort on the way out
                    entity.undeclare()  # type: ignore[attr-defined]
            self._keep.clear()
            self.session.close()
            self.session = None

    @property
    def _s(self) -> zenoh.Session:
        if self.session is None:
            raise BusError("the bus is not open")
        return self.session

    # --- the queue --------------------------------------------------------------------

    def _enqueue(self, event: BusEvent) -> None:
        if event.kind == "msg" and self.events.qsize() >= self.max_queued:
            self.overflow += 1  # a flood: shed it like loss on the network
            return
        self.events.put_nowait(event)

    def wake(self) -> None:
        """Make the owner's loop run now (e.g. a driver's completion arrived)."""
        self.events.put_nowait(BusEvent("wake", ""))

    # --- declarations -----------------------------------------------------------------

    def subscribe(self, key: str, callback: Callable[[str, bytes], None] | None = None) -> None:
        """Samples on ``key``: enqueued as ``msg`` events, or handed to ``callback(key, payload)``.

        A callback runs on a Zenoh thread: it must only store or enqueue, never block.
        """
        def declare(session: zenoh.Session, gen: int) -> object:
            def on_sample(sample: zenoh.Sample) -> None:
                if gen != self._gen:
                    return  # a session closed by reopen()
                k, payload = str(sample.key_expr), sample.payload.to_bytes()
                if callback is None:
                    self._enqueue(BusEvent("msg", k, payload))
                    return
                try:
                    callback(k, payload)
                except Exception:  # zenoh would swallow it silently: say it
                    log.exception("subscriber callback on %s failed", key)

            return session.declare_subscriber(key, on_sample)

        self._declare(declare)

    def _declare(self, declare: Callable[[zenoh.Session, int], object]) -> None:
        self._keep.append(declare(self._s, self._gen))
        self._declared.append(declare)

    def declare_token(self, key: str) -> None:
        self._declare(lambda session, gen: session.liveliness().declare_token(key))

    def watch_liveliness(self, pattern: str) -> None:
        """``alive`` / ``gone`` events for the tokens under ``pattern`` (the present ones first)."""
        def declare(session: zenoh.Session, gen: int) -> object:
            def on_token(sample: zenoh.Sample) -> None:
                if gen != self._gen:
                    return  # a session closed by reopen(): its links are gone, not its peers
                kind: BusEventKind = "alive" if sample.kind == zenoh.SampleKind.PUT else "gone"
                self._enqueue(BusEvent(kind, str(sample.key_expr)))

            return session.liveliness().declare_subscriber(pattern, on_token, history=True)

        self._declare(declare)

    def serve(self, key: str, answer: Callable[[], bytes]) -> None:
        """A queryable answering with ``answer()``, which must not block (it runs on Zenoh's thread)."""
        def on_query(query: zenoh.Query) -> None:
            try:
                query.reply(key, answer())
            except Exception:  # a failing answer must not kill the callback thread
                log.exception("queryable %s failed", key)

        self._declare(lambda session, gen: session.declare_queryable(key, on_query))

    # --- traffic ----------------------------------------------------------------------

    def put(self, key: str, payload: bytes) -> bool:
        """Send one message; returns False if the fault injector dropped it.

        Copies the fault spec delays go to the delay line: this never waits.
        """
        with self._lock:
            self.sent += 1
            if self.drop and self._rng.random() < self.drop:
                self.dropped += 1
                return False
            delays = self.faults.decide_payload(payload, self._fault_rng) if self.faults else [0.0]
            if not delays:
                self.dropped += 1
                return False
            self.duplicated += len(delays) - 1
            late = [d for d in delays if d > 0]
            if late and self._delay_line is None:
                self._delay_line = DelayLine(lambda k, p: self._s.put(k, p))  # the session of the moment
        for d in delays:
            if d <= 0:
                self._s.put(key, payload)
            else:
                self.delayed += 1
                assert self._delay_line is not None
                self._delay_line.push(d, key, payload)
        return True

    def query(self, selector: str, timeout_s: float = 1.0) -> list[tuple[str, bytes]]:
        """All replies to a query as (key, payload), blocking, bounded by ``timeout_s``: for
        feeders and tools.  The key says who answered (protocol/keys.py: it names its sender)."""
        out = []
        # (zenoh 1.10.2's stubs type ``consolidation`` as a ConsolidationMode; the session takes
        # the QueryConsolidation this passes, as every query here has since the first release)
        replies = self._s.get(selector, timeout=timeout_s, target=zenoh.QueryTarget.ALL,  # type: ignore[call-overload]
                              consolidation=zenoh.QueryConsolidation(zenoh.ConsolidationMode.NONE))
        for reply in replies:
            if reply.ok is not None:
                out.append((str(reply.ok.key_expr), reply.ok.payload.to_bytes()))
        return out

    def query_async(self, selector: str, tag: str, timeout_s: float = 1.0) -> None:
        """A query that never blocks: each answer arrives as a ``reply`` event tagged ``tag``,
        then one ``reply_done`` (after the last answer, or at the timeout)."""
        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                self.events.put_nowait(BusEvent("reply", str(reply.ok.key_expr), reply.ok.payload.to_bytes(), tag))

        def on_done() -> None:
            self.events.put_nowait(BusEvent("reply_done", selector, b"", tag))

        self._s.get(selector, zenoh.handlers.Callback(on_reply, on_done), timeout=timeout_s,  # type: ignore[call-overload]
                    target=zenoh.QueryTarget.ALL,
                    consolidation=zenoh.QueryConsolidation(zenoh.ConsolidationMode.NONE))

    def live_tokens(self, pattern: str, timeout_s: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens currently alive under ``pattern``."""
        keys = []
        for reply in self._s.liveliness().get(pattern, timeout=timeout_s):
            if reply.ok is not None:
                keys.append(str(reply.ok.key_expr))
        return keys
