"""Every order a robot knows of, one record each, forgotten in one place.

A robot keeps, per order: the Order itself (when it received it), the tenderer it
believes in and the best claim to tender it that it heard (the authority table:
roles/authority.py reads them), its own tender when it is the order's tenderer, when it
last heard of the order, since when it is finished, which robots get calls for bids with
the pool in full (they said they lack the order), the award sequence numbers that fence
older order states, and the flags of its own bookkeeping (the settled state published, a
succession under way).  All of it lives in
one :class:`OrderRecord`, so :meth:`OrderBook.forget` drops all of it at once.

Retention (:meth:`OrderBook.due`): a tendered order whose jobs are all done is forgotten
:data:`FINISHED_RETENTION_S` after; one this robot does not tender and holds nothing of,
:data:`ORDER_RETENTION_S` after it last heard of it.  Forgotten ids are remembered (the
last :data:`MAX_FORGOTTEN`), so a late repeat of an Order is not tendered again.
"""

from __future__ import annotations

import logging
from collections.abc import Callable, Collection
from dataclasses import dataclass, field
from typing import Protocol

import msgspec

from tendernet.agent.roles.election import Claim
from tendernet.agent.roles.send import Send
from tendernet.protocol.messages import (
    Bid,
    CallForBids,
    Capabilities,
    Confirm,
    Contracts,
    Decline,
    JobSpec,
    NoBid,
    Order,
    OrderState,
    Progress,
    Result,
)

log = logging.getLogger("tendernet.agent")

# A tendered order whose jobs are all done is forgotten this long after: late repeats of
# its results and the bidders' last state questions are over by then.
FINISHED_RETENTION_S = 60.0
# A robot that is not an order's tenderer and holds nothing open of it forgets the order
# this long after it last heard of it (it only needed it for a take-over).
ORDER_RETENTION_S = 600.0
MAX_FORGOTTEN = 10_000  # ids of forgotten orders remembered, so a late repeat of an Order is not tendered again
# The work a robot accepts in flight, in jobs of the orders it holds (until they are forgotten):
# per submitter, and from all submitters.  An order is ~1 KB per job in an agent (the Order,
# its pools, the bidder's prices: 300 orders x 5000 jobs took agents to 1.3 GiB), so these
# bound an agent's order memory at ~20 MB per submitter and ~200 MB in all; a warehouse
# shift (200 orders of a few jobs at once) is far below.  Orders beyond them are refused
# (the feeder repeats an order until it is taken, so an honest one is taken once work ends).
MAX_JOBS_PER_SUBMITTER = 20_000
MAX_JOBS_IN_FLIGHT = 200_000


class Tender(Protocol):
    """What the agent loop asks of an order's tender (roles/tenderer.py ``OrderTender``, or a test's stub).

    Read-only to the loop but for ``changed_at`` (set to say the state at once) and
    ``completed`` (a take-over adds what is already done)."""

    changed_at: float

    @property
    def order(self) -> Order: ...
    @property
    def epoch(self) -> int: ...
    @property
    def objective(self) -> str: ...
    @property
    def assigned(self) -> dict[str, str]: ...
    @property
    def completed(self) -> set[str]: ...
    @property
    def improved(self) -> bool: ...
    @property
    def cfp(self) -> CallForBids | None: ...
    @property
    def phase(self) -> str: ...
    @property
    def round(self) -> int: ...
    @property
    def repairs(self) -> int: ...
    @property
    def suspects(self) -> Collection[tuple[str, ...]]: ...
    @property
    def latencies(self) -> list[float]: ...
    @property
    def awards(self) -> int: ...
    @property
    def messages_out(self) -> int: ...
    @property
    def first_open(self) -> float | None: ...
    @property
    def confirmed_at(self) -> dict[str, float]: ...

    def tick(self, now: float, live: dict[str, Capabilities],
             known: dict[str, Capabilities] | None = None) -> list[Send]: ...
    def settled(self) -> bool: ...
    def open_jobs(self) -> bool: ...
    def wants_improvement(self) -> bool: ...
    def start_transfers(self, transfers: list[tuple[str, str, str]], now: float,
                        planned: dict[str, list[str]] | None = None) -> None: ...
    def state_worth_repeating(self, now: float) -> bool: ...
    def state(self) -> OrderState: ...
    def reconcile(self, lists: dict[str, Contracts], now: float) -> list[Send]: ...
    def on_robot_lost(self, robot: str, now: float) -> None: ...
    def on_answer(self, msg: Bid | NoBid) -> None: ...
    def on_confirm(self, msg: Confirm, now: float) -> list[Send]: ...
    def on_decline(self, msg: Decline, now: float) -> None: ...
    def on_result(self, msg: Result, now: float) -> list[Send]: ...
    def on_progress(self, msg: Progress) -> None: ...
    def may_report(self, robot: str, job_id: str) -> bool: ...


@dataclass
class OrderRecord:
    """All a robot keeps about one order (see the module's docstring)."""

    order_id: str
    order: Order | None = None  # None: known only from a contract or a state (e.g. restarted from its journal)
    believed: str | None = None  # the tenderer this peer believes in ("" : nobody live); None: not decided
    claim: Claim | None = None  # the best claim to tender it this robot heard (roles/election.py outranks)
    tender: Tender | None = None  # this robot's own tender of it
    heard_at: float | None = None
    finished_since: float | None = None
    full_pool_to: set[str] = field(default_factory=set)  # robots that said they lack the order
    # job -> (tenderer, sequence number) of the award this robot last confirmed: an order
    # state that tenderer stamped before it is older than the award, and must not take the
    # job away (states and awards arrive on different subscriptions, so out of order)
    award_seq: dict[str, tuple[str, int]] = field(default_factory=dict)
    said_settled: bool = False  # its settled state was published (tendered orders)
    succession: bool = False  # this robot is taking it over from a tenderer that left
    _jobs: dict[str, JobSpec] | None = None  # its jobs by id, built on first use
    _jobs_of: Order | None = None


@dataclass
class OrderBook:
    records: dict[str, OrderRecord] = field(default_factory=dict)
    forgotten: dict[str, None] = field(default_factory=dict)  # pruned order ids, oldest first (bounded)
    # this robot's tenders by order: an index of records[...].tender, kept by the book alone
    tenders: dict[str, Tender] = field(default_factory=dict)
    on_tenders_changed: Callable[[], None] = lambda: None  # (the journal of tendered orders)
    _named_cfp: tuple[CallForBids, CallForBids] | None = None
    _fencing: set[str] = field(default_factory=set)  # orders with award sequence numbers kept
    jobs_by_submitter: dict[str, int] = field(default_factory=dict)  # jobs of the Orders held, per sender

    # --- records ------------------------------------------------------------------------

    def get(self, order_id: str) -> OrderRecord | None:
        return self.records.get(order_id)

    def record(self, order_id: str) -> OrderRecord:
        rec = self.records.get(order_id)
        if rec is None:
            rec = self.records[order_id] = OrderRecord(order_id)
        return rec

    def order(self, order_id: str) -> Order | None:
        rec = self.records.get(order_id)
        return None if rec is None else rec.order

    def knows(self, order_id: str) -> bool:
        """Whether this robot holds the Order itself."""
        rec = self.records.get(order_id)
        return rec is not None and rec.order is not None

    def order_ids(self) -> list[str]:
        """The orders this robot holds, sorted."""
        return sorted(o for o, rec in self.records.items() if rec.order is not None)

    @property
    def orders(self) -> dict[str, Order]:
        """The Orders this robot holds, by id (a copy: change them through the book)."""
        return {o: rec.order for o, rec in self.records.items() if rec.order is not None}

    @property
    def claimed_by(self) -> dict[str, str]:
        """The tenderer this robot believes in, per order where it decided (a copy)."""
        return {o: rec.believed for o, rec in self.records.items() if rec.believed is not None}

    @property
    def claims(self) -> dict[str, Claim]:
        """The best claim heard per order (a copy)."""
        return {o: rec.claim for o, rec in self.records.items() if rec.claim is not None}

    def room_for(self, order: Order) -> bool:
        """Whether ``order``'s jobs fit its submitter's and the robot's bounds of work in flight."""
        jobs = len(order.jobs)
        return (self.jobs_by_submitter.get(order.sender, 0) + jobs <= MAX_JOBS_PER_SUBMITTER
                and sum(self.jobs_by_submitter.values()) + jobs <= MAX_JOBS_IN_FLIGHT)

    def add(self, order: Order, now: float) -> OrderRecord:
        rec = self.record(order.order_id)
        if rec.order is not None:
            self._release(rec.order)
        self.jobs_by_submitter[order.sender] = self.jobs_by_submitter.get(order.sender, 0) + len(order.jobs)
        rec.order = order
        rec.heard_at = now
        return rec

    def heard(self, order_id: str, now: float) -> None:
        """Something about a held order arrived (retention counts from the last of it)."""
        rec = self.records.get(order_id)
        if rec is not None and rec.order is not None:
            rec.heard_at = now

    def believed(self, order_id: str) -> str | None:
        rec = self.records.get(order_id)
        return None if rec is None else rec.believed

    def believe(self, order_id: str, tenderer: str) -> None:
        self.record(order_id).believed = tenderer

    def claim(self, order_id: str) -> Claim | None:
        rec = self.records.get(order_id)
        return None if rec is None else rec.claim

    def believing(self, robot: str) -> list[str]:
        """Orders whose believed tenderer is ``robot``."""
        return [o for o, rec in list(self.records.items()) if rec.believed == robot]

    def unelected(self) -> list[Order]:
        """Held orders with no tenderer decided yet (held back while alone), by id."""
        return [rec.order for o, rec in sorted(self.records.items()) if rec.order is not None and rec.believed is None]

    # --- this robot's tenders -------------------------------------------------------------

    def tender(self, order_id: str) -> Tender | None:
        return self.tenders.get(order_id)

    def start_tender(self, order_id: str, tender: Tender) -> None:
        self.record(order_id).tender = tender
        self.tenders[order_id] = tender
        self.on_tenders_changed()

    def step_down(self, order_id: str) -> bool:
        """This robot no longer tenders ``order_id``; False if it did not."""
        rec = self.records.get(order_id)
        if rec is None or rec.tender is None:
            return False
        rec.tender = None
        del self.tenders[order_id]
        self.on_tenders_changed()
        return True

    def tendered_orders(self) -> dict[str, Order]:
        return {o: t.order for o, t in self.tenders.items()}

    # --- jobs and pools ---------------------------------------------------------------------

    def jobs_of(self, order_id: str) -> dict[str, JobSpec] | None:
        """The jobs of an order this robot holds, by id (None: it holds no such order)."""
        rec = self.records.get(order_id)
        if rec is None or rec.order is None:
            return None
        if rec._jobs is None or rec._jobs_of is not rec.order:
            rec._jobs, rec._jobs_of = {j.job_id: j for j in rec.order.jobs}, rec.order
        return rec._jobs

    def in_order(self, cfp: CallForBids) -> bool:
        """Whether every job ``cfp`` calls for, in full or by name, is one of its order's."""
        known = self.jobs_of(cfp.order_id) or {}
        return all(j.job_id in known for j in cfp.pool) and all(i in known for i in cfp.pool_ids)

    def named(self, cfp: CallForBids, robot: str) -> CallForBids:
        """``cfp`` as sent to ``robot``: its pool by job names (CallForBids.pool_ids) unless
        ``robot`` said it lacks the order; the named call is made once per call."""
        rec = self.records.get(cfp.order_id)
        if not cfp.pool or (rec is not None and robot in rec.full_pool_to):
            return cfp
        if self._named_cfp is None or self._named_cfp[0] is not cfp:
            self._named_cfp = (cfp, msgspec.structs.replace(cfp, pool=[], pool_ids=[j.job_id for j in cfp.pool]))
        return self._named_cfp[1]

    def resolved(self, cfp: CallForBids) -> CallForBids | None:
        """A call for bids with its pool in full: named jobs looked up in the order this robot
        holds (None: it holds no such order, or the order has no job of one of the names)."""
        jobs = self.jobs_of(cfp.order_id)
        try:
            return None if jobs is None else msgspec.structs.replace(
                cfp, pool=[jobs[i] for i in cfp.pool_ids], pool_ids=[])
        except KeyError:  # (a held order's own names were checked by the authority rules; this is the rest)
            return None

    # --- fencing older states by newer awards --------------------------------------------------

    def confirmed(self, order_id: str, job_id: str, tenderer: str, seq: int) -> None:
        self.record(order_id).award_seq[job_id] = (tenderer, seq)
        self._fencing.add(order_id)

    def fenced(self, state: OrderState, me: str, held: set[tuple[str, str]]) -> OrderState:
        """``state`` with the jobs this robot confirmed after the state was stamped counted as
        pending to it (the bidder then keeps them: the state is older than their award).
        Only held jobs need the fence: the others' entries are dropped here."""
        for order_id in list(self._fencing):
            fencing = self.records.get(order_id)
            if fencing is not None:
                for job in [j for j in fencing.award_seq if (order_id, j) not in held]:
                    del fencing.award_seq[job]
            if fencing is None or not fencing.award_seq:
                self._fencing.discard(order_id)
        rec = self.records.get(state.order_id)
        if rec is None:
            return state
        newer = {job: me for job, (sender, seq) in rec.award_seq.items() if sender == state.sender and seq > state.seq}
        if not newer:
            return state
        return msgspec.structs.replace(state, pending={**state.pending, **newer})

    # --- retention ----------------------------------------------------------------------------

    def due(self, now: float, holding: set[str], improving: Callable[[str], bool],
            taking_over: Callable[[str], bool]) -> list[str]:
        """The orders to forget now (see the module's docstring).

        ``holding``: orders of which this robot holds an open contract; ``improving`` /
        ``taking_over(order_id)``: that work on it is in flight, and it is not forgotten yet.
        """
        due = []
        for order_id, rec in list(self.records.items()):
            if rec.order is None:
                continue  # known only from contracts or states: it goes with them (drop_orphans)
            if rec.tender is not None:
                t = rec.tender
                if not (t.settled() and set(t.assigned) <= t.completed and not improving(order_id)):
                    rec.finished_since = None
                    continue
                if rec.finished_since is None:
                    rec.finished_since = now
                if now - rec.finished_since >= FINISHED_RETENTION_S:
                    due.append(order_id)
            elif order_id not in holding and not taking_over(order_id) and (
                    now - (rec.heard_at if rec.heard_at is not None else now) >= ORDER_RETENTION_S
                    or now - (rec.finished_since if rec.finished_since is not None else now) >= FINISHED_RETENTION_S):
                due.append(order_id)
        return due

    def _release(self, order: Order) -> None:
        left = self.jobs_by_submitter.get(order.sender, 0) - len(order.jobs)
        if left > 0:
            self.jobs_by_submitter[order.sender] = left
        else:
            self.jobs_by_submitter.pop(order.sender, None)

    def drop_orphans(self, holding: set[str]) -> None:
        """Drop the records of orders this robot never received and holds nothing of any more
        (a contract's tenderer, claims, award numbers): they mattered while it held a job.
        Not remembered as forgotten: the Order itself may still come (the feeder repeats it)."""
        for order_id in [o for o, rec in self.records.items()
                         if rec.order is None and rec.tender is None and o not in holding]:
            del self.records[order_id]
            self._fencing.discard(order_id)

    def finished(self, order_id: str, now: float) -> None:
        """Its tenderer stated it done (this robot does not tender it)."""
        rec = self.records.get(order_id)
        if rec is not None and rec.finished_since is None:
            rec.finished_since = now

    def forget(self, order_id: str) -> bool:
        """Drop everything about ``order_id``; True if this robot tendered it."""
        log.info("forgetting finished order %s", order_id)
        rec = self.records.pop(order_id, None)
        if rec is not None and rec.order is not None:
            self._release(rec.order)
        self._fencing.discard(order_id)
        tendered = self.tenders.pop(order_id, None) is not None
        if tendered:
            self.on_tenders_changed()
        self.forgotten[order_id] = None
        while len(self.forgotten) > MAX_FORGOTTEN:
            del self.forgotten[next(iter(self.forgotten))]
        return tendered
