"""The query side of a robot: its own contracts answer, and the contracts queries it has in flight.

Every robot serves ``<fleet>/contracts/<robot>``: what it holds, in execution order, with
what an operator's ``status`` shows beside (bad messages per key, refusals, faults, the
journal's state).  :class:`ContractsAnswer` keeps that answer encoded and re-encodes it only
when what it says changed (the queryable's callback runs on a Zenoh thread and only reads
the bytes).

A robot asks the others for their lists without ever blocking its loop: the query is sent
with ``Bus.query_async``, the replies come back as events tagged with the query, and the
work continues (:class:`ContractQueries`) when the last one (``reply_done``) arrives or the
query's own deadline passes.  A ``probe`` asks one robot only.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from typing import Literal

from tendernet.protocol import keys
from tendernet.protocol.messages import MAX_MESSAGE_BYTES, Contracts, Msg, encode

log = logging.getLogger("tendernet.agent")

# A contracts query waits this long for the last live robot: loopback answers in
# milliseconds, a frozen peer is only noticed after the lease; the query is asynchronous,
# so the loop goes on answering calls for bids meanwhile.
QUERY_TIMEOUT_S = 1.0
QUERY_GRACE_S = 0.5  # a query with no "reply_done" this long after its timeout ends with what it has

Purpose = Literal["improve", "take_over", "audit", "probe"]


@dataclass
class PendingQuery:
    """A contracts query in flight: what it is for, about what (an order, "*", or the robot a
    probe asks), until when, and what has come back."""

    purpose: Purpose
    order_id: str
    deadline: float
    replies: dict[str, Contracts] = field(default_factory=dict)


@dataclass
class ContractQueries:
    """The contracts queries this robot has in flight."""

    fleet: str
    me: str
    in_flight: dict[str, PendingQuery] = field(default_factory=dict)  # tag -> query
    _n: int = 0

    def asking(self, purpose: Purpose, order_id: str) -> bool:
        return any(q.purpose == purpose and q.order_id == order_id for q in self.in_flight.values())

    def start(self, purpose: Purpose, order_id: str, now: float) -> tuple[str, str]:
        """Record a new query; returns its (selector, tag) for ``Bus.query_async``.

        Recorded before it is sent: if it cannot even be sent, its deadline still ends it."""
        self._n += 1
        tag = f"{purpose}/{order_id}/{self._n}"
        self.in_flight[tag] = PendingQuery(purpose, order_id, now + QUERY_TIMEOUT_S + QUERY_GRACE_S)
        selector = keys.contracts(self.fleet, order_id) if purpose == "probe" else keys.contracts_all(self.fleet)
        return selector, tag

    def done(self, tag: str) -> PendingQuery | None:
        """The query ``tag`` has all its replies (None: it already ended)."""
        return self.in_flight.pop(tag, None)

    def reply(self, tag: str, msg: Msg, live: set[str]) -> None:
        """One reply: kept if it is a live peer's own contracts (a robot's own answer is read locally)."""
        q = self.in_flight.get(tag)
        if q is not None and isinstance(msg, Contracts) and msg.robot == msg.sender and msg.robot in live \
                and msg.robot != self.me:
            q.replies[msg.robot] = msg

    def expired(self, now: float) -> list[PendingQuery]:
        """The queries past their deadline with no ``reply_done``: they end with what came back."""
        ended = [tag for tag, q in self.in_flight.items() if now >= q.deadline]
        return [self.in_flight.pop(tag) for tag in ended]


@dataclass
class ContractsAnswer:
    """This robot's encoded contracts answer, re-encoded only when its snapshot changes."""

    data: bytes = b""
    _snapshot: Hashable = None
    _too_big_said: bool = False

    def refresh(self, snapshot: Hashable, build: Callable[[], Contracts]) -> bool:
        """Re-encode if ``snapshot`` differs from the last one; True if it was too big for peers
        (said once, the first time: improvement and take-over will miss it)."""
        if snapshot == self._snapshot:
            return False
        self._snapshot = snapshot
        self.data = encode(build())
        if len(self.data) <= MAX_MESSAGE_BYTES or self._too_big_said:
            return False
        self._too_big_said = True
        log.warning("this robot's contracts answer is %d bytes, above what peers decode (%d): "
                    "improvement and take-over will miss it", len(self.data), MAX_MESSAGE_BYTES)
        return True
