"""The one module that owns a Zenoh session.

Callbacks only enqueue (ZENOH.md pitfall 2: a slow callback stalls the whole link);
the agent's single thread takes events off the queue.  The session is always closed,
also on errors (pitfall 1: a live subscriber at exit hangs the process).  Fault
injection lives here too: with ``drop`` > 0 each outgoing message is dropped with that
probability, from a seeded generator, so chaos runs are repeatable.
"""

from __future__ import annotations

import contextlib
import json
import logging
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import zenoh

log = logging.getLogger("tendernet.transport")


@dataclass(frozen=True)
class Event:
    kind: str  # "msg" | "alive" | "gone"
    key: str
    payload: bytes = b""


def peer_config(listen: list[str], connect: list[str], lease_ms: int = 2000, base_file: str = "") -> zenoh.Config:
    """A peer-mode config: explicit endpoints, multicast scouting off (ZENOH.md, pitfall 5)."""
    cfg = zenoh.Config.from_file(base_file) if base_file else zenoh.Config()
    cfg.insert_json5("mode", '"peer"')
    cfg.insert_json5("scouting/multicast/enabled", "false")
    cfg.insert_json5("listen/endpoints", json.dumps(listen))
    cfg.insert_json5("connect/endpoints", json.dumps(connect))
    cfg.insert_json5("connect/retry", json.dumps({"period_init_ms": 100, "period_max_ms": 1000,
                                                  "period_increase_factor": 2}))
    cfg.insert_json5("transport/link/tx/lease", str(lease_ms))
    cfg.insert_json5("transport/shared_memory/transport_optimization/messages", '["put"]')  # pitfall 7
    return cfg


class Transport:
    """A Zenoh peer session feeding one event queue; use as a context manager."""

    def __init__(self, config: zenoh.Config, drop: float = 0.0, seed: int = 0) -> None:
        self._config = config
        self.events: queue.Queue[Event] = queue.Queue()
        self.drop = drop
        self._rng = np.random.default_rng(seed)
        self._lock = threading.Lock()
        self._keep: list[object] = []  # declared entities live as long as the session
        self.session: zenoh.Session | None = None
        self.sent = 0
        self.dropped = 0

    def __enter__(self) -> Transport:
        self.session = zenoh.open(self._config)
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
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
            raise RuntimeError("transport is not open")
        return self.session

    def subscribe(self, key: str) -> None:
        def on_sample(sample: zenoh.Sample) -> None:
            self.events.put_nowait(Event("msg", str(sample.key_expr), sample.payload.to_bytes()))

        self._keep.append(self._s.declare_subscriber(key, on_sample))

    def declare_token(self, key: str) -> None:
        self._keep.append(self._s.liveliness().declare_token(key))

    def watch_liveliness(self, pattern: str) -> None:
        def on_token(sample: zenoh.Sample) -> None:
            kind = "alive" if sample.kind == zenoh.SampleKind.PUT else "gone"
            self.events.put_nowait(Event(kind, str(sample.key_expr)))

        self._keep.append(self._s.liveliness().declare_subscriber(pattern, on_token, history=True))

    def serve(self, key: str, answer: Callable[[], bytes]) -> None:
        """A queryable answering with ``answer()``, which must not block (it runs on Zenoh's thread)."""
        def on_query(query: zenoh.Query) -> None:
            try:
                query.reply(key, answer())
            except Exception:  # a failing answer must not kill the callback thread
                log.exception("queryable %s failed", key)

        self._keep.append(self._s.declare_queryable(key, on_query))

    def put(self, key: str, payload: bytes) -> bool:
        """Send one message; returns False if the fault injector dropped it."""
        with self._lock:
            self.sent += 1
            if self.drop and self._rng.random() < self.drop:
                self.dropped += 1
                return False
        self._s.put(key, payload)
        return True

    def query(self, selector: str, timeout_s: float = 1.0) -> list[bytes]:
        """All replies to a query (blocking, bounded by ``timeout_s``)."""
        out = []
        replies = self._s.get(selector, timeout=timeout_s, target=zenoh.QueryTarget.ALL,
                              consolidation=zenoh.QueryConsolidation(zenoh.ConsolidationMode.NONE))
        for reply in replies:
            if reply.ok is not None:
                out.append(reply.ok.payload.to_bytes())
        return out

    def live_tokens(self, pattern: str, timeout_s: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens currently alive under ``pattern``."""
        keys = []
        for reply in self._s.liveliness().get(pattern, timeout=timeout_s):
            if reply.ok is not None:
                keys.append(str(reply.ok.key_expr))
        return keys
