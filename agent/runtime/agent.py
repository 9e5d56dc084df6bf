"""One robot's agent process: a bidder always, the tenderer of the orders it is elected for.

A single thread runs everything: Zenoh callbacks enqueue events, :meth:`Agent.step`
takes them off, hands them to the pure roles and sends what the roles return.  The agent
is the loop and the wiring; what it knows lives in rooms of their own:

* :mod:`~tendernet.agent.runtime.membership`: who is live, what each robot announced,
  isolation, and the watches for a stale view (BLIND, MUTE, the rebuild after a reopen);
* :mod:`~tendernet.agent.runtime.orderbook`: one record per order, forgotten in one place;
* :mod:`~tendernet.agent.roles.authority`: who may say what (the refusal rules);
* :mod:`~tendernet.agent.runtime.queries`: the contracts answer and the queries in flight;
* :mod:`~tendernet.agent.runtime.improvement`: the improvement step's searches.

Nothing can raise out of this loop: an undecodable or invalid message is counted per key
expression it arrived on (what a sender cannot forge) and logged with rate limits
(:mod:`tendernet.protocol.badlog`).  Every other thing the loop runs is guarded: a failure
is counted in :attr:`Agent.faults` per kind (shown by ``tendernet status``), logged once
per kind with its traceback, and the robot goes on.  The test rig fails any test whose
agent recorded a fault the test did not declare (tests/conftest.py).

The loop never blocks on the network: the contract lists an improvement step, a take-over
or an audit needs are asked for with ``query_async`` and continue when the replies are in.

Testability seam: ``Agent(..., clock=...)`` is the only source of time of :meth:`Agent.step`,
and ``Agent.open(bus=..., driver=...)`` takes an open bus (any :class:`BusLike`) and a driver.
"""

from __future__ import annotations

import itertools
import logging
import queue
import time
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol, TypeVar

import msgspec
import numpy as np

from tendernet.agent.costs import travel_costs
from tendernet.agent.drivers.base import Driver
from tendernet.agent.drivers.factory import make_driver
from tendernet.agent.planning.credit import CreditParams
from tendernet.agent.planning.ga import GAParams
from tendernet.agent.roles.authority import Authority
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.executor import Executor
from tendernet.agent.roles.send import Send
from tendernet.agent.roles.steplog import StepLog
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.agent.runtime.bidding import BidDesk
from tendernet.agent.runtime.improvement import ImprovementStep
from tendernet.agent.runtime.improver import Improver, InlineImprover, ProcessImprover
from tendernet.agent.runtime.intake import Intake
from tendernet.agent.runtime.journal import Journal
from tendernet.agent.runtime.membership import Membership
from tendernet.agent.runtime.orderbook import OrderBook, Tender
from tendernet.agent.runtime.power import attach_battery, soc_of
from tendernet.agent.runtime.queries import QUERY_TIMEOUT_S, ContractQueries, ContractsAnswer, PendingQuery, Purpose
from tendernet.agent.runtime.succession import Resubmission, Succession
from tendernet.agent.runtime.tendering import TenderDesk
from tendernet.protocol import keys, security
from tendernet.protocol.bus import Bus, BusEvent, BusLike, peer_config
from tendernet.protocol.errors import TendernetError
from tendernet.protocol.fleet import FleetConfig
from tendernet.protocol.messages import (
    Award,
    Awarded,
    Bid,
    CallForBids,
    Cancel,
    Capabilities,
    Confirm,
    Contracts,
    CreditUpdate,
    Decline,
    Msg,
    NoBid,
    Order,
    OrderState,
    Progress,
    Result,
    encode,
)
from tendernet.protocol.replay import Sequencer

log = logging.getLogger("tendernet.agent")
R = TypeVar("R")


class DuplicateIdentity(TendernetError):
    """Another live agent already speaks as this robot: a second one is refused (issue 8)."""


class StopFlag(Protocol):
    def is_set(self) -> bool: ...


# An award priced by insertion alone leaves the list untidied until no award came this long
# (the auction's rounds follow each other within ~0.1 s; a tidy in between would delay them)
TIDY_QUIET_S = 0.5
STEP_TIMEOUT_S = 0.02  # a step waits this long for the first event: timers run at >= 50 Hz when idle
# Events handled per step before the timers run: a flood of messages cannot starve the
# tenderers' deadlines (bid 0.5 s, confirm 0.3 s on loopback), and 500 decode in ~10 ms.
MAX_EVENTS_PER_STEP = 500
PRUNE_EVERY_S = 1.0  # how often the order book's retention rules are applied
MAX_SEES = 1024  # Capabilities.sees is bounded on the wire (protocol/messages.py)
# A robot whose journal and its previous generation were both unusable takes no new work
# for this long after joining: the tenderers see (in its contracts answer) that it lost
# its list, re-tender what they believed it held, and their states reach it.  Also after a
# pause of its process past its lease, or a stale view: its session is opened again.
RECOVER_S = 6.0
# How often a tenderer with open jobs checks its orders against what the robots hold
# (OrderTender.reconcile: a discrepancy is repaired when two audits in a row find it).
AUDIT_EVERY_S = 2.0


@dataclass
class Agent:
    fleet: FleetConfig
    robot_id: str
    journal_path: Path | None = None
    drop: float = 0.0
    seed: int = 0
    extra_connect: list[str] = field(default_factory=list)
    clock: Callable[[], float] = time.monotonic  # the only time source of step() and its timers
    # where the improvement step's search runs; None: a worker process when this agent opens
    # its own Zenoh session, else (a bus handed in, e.g. a fake network) inline, in the loop.
    # The improvement step holds it (Agent.improvement.improver).
    improver: Improver | None = None

    def __post_init__(self) -> None:
        me = self.me = self.fleet.robot(self.robot_id)
        boot, counter = f"{int(time.time() * 1000) % 10**9:09d}", itertools.count()
        self._id_prefix = f"{me.id}.{boot}."  # what tells this process's messages from a namesake's
        self.next_id = lambda: f"{self._id_prefix}{next(counter)}"
        self.journal = Journal(self.journal_path, me.id)
        self.timing = self.fleet.timing
        self.credit_params = CreditParams(**msgspec.structs.asdict(self.fleet.credit))  # validated there
        self.bidder = make_bidder(self.fleet, me.id, self.seed, self.journal, self.next_id, self.credit_params)
        self.cost_fn = self.bidder.cost_fn
        self.recovering_until: float | None = None  # set at open() when the journal was lost
        # orders this robot tendered before it restarted: submitted again, as a feeder would
        self.resubmission = Resubmission(dict(self.journal.orders), self._resubmitted)
        self.members = Membership(me.id, frozenset(r.id for r in self.fleet.robots), self.timing.announce_s)
        self.book = OrderBook(on_tenders_changed=lambda: self.journal.save_orders(self.book.tendered_orders()))
        self.authority = Authority(me.id, self.book, self.members.live,
                                   lambda: (*self.bidder.held, *self.bidder.completed), self.credit_params.beta,
                                   robots=self.members.fleet_ids)
        # the principals whose replay windows invented names cannot evict: the robots, the
        # fleet's clients (a secured fleet's [tls] clients; the lab default's feeder)
        clients = frozenset(self.fleet.tls.clients if self.fleet.tls is not None else ("feeder",))
        self.intake = Intake(self.members, self.book, self.authority, self.clock, clients=clients)
        self.queries = ContractQueries(self.fleet.name, me.id)
        self.improvement = ImprovementStep(self.improver or InlineImprover(), self.fleet.metric, self.cost_fn)
        self.succession = Succession(me.id, self.book, self.members, self.authority, self.queries,
                                     ask=self._start_query, new_tender=self._new_tender, warm=self._warm)
        self.desk = TenderDesk(self.book, self.members, self.queries, self.improvement, self._send,
                               self._start_query, self._guard)
        self.bids = BidDesk(me.id, self.bidder, self.book, self.authority, self._send, self.next_id)
        self.answer = ContractsAnswer(encode(self.bidder.contracts()))
        self._seq_start = time.time_ns()
        self.sequencer = Sequencer(self._seq_start)  # stamps what this robot sends (protocol/replay.py)
        self.duplicate_of: str | None = None  # set when an older agent speaks as this robot: run() ends
        self.broken: str | None = None  # set when its session could not be opened again: run() ends
        self.faults: Counter[str] = Counter()  # failures of the loop's own work, per kind (see _guard)
        self._next_prune = self._next_audit = self._next_announce = 0.0
        self._own_bus = False
        self._batch_at = 0.0  # when the step's batch of events began (see step)
        self._pauses = 0  # pauses of this process past its lease that the bus reported (see _resumed)
        self.executor: Executor | None = None
        self.bus: BusLike | None = None

    # --- wiring -----------------------------------------------------------------------

    def open(self, bus: BusLike | None = None, driver: Driver | None = None) -> BusLike:
        """Join the fleet: declare keys, the contracts queryable, the token; build the executor.

        ``bus``: an open bus to use (this agent will not close it) instead of opening a
        Zenoh session; ``driver``: the driver to execute with instead of the fleet file's.
        """
        if bus is None:
            bus = open_bus(self.fleet, self.me.id, self.extra_connect, self.drop, self.seed)
            self._own_bus = True
            if self.improver is None:
                self.improvement.improver = ProcessImprover()
        self.bus = bus
        f, me = self.fleet.name, self.me.id
        try:
            for key in (keys.inbox_of(f, me), keys.order_all(f), keys.news_all(f), keys.caps_all(f)):
                bus.subscribe(key)
            bus.serve(keys.contracts(f, me), lambda: self.answer.data)
            if bus.live_tokens(keys.alive(f, me)):  # a namesake already live (seen if already linked)
                raise DuplicateIdentity(
                    f"robot {me} is already live in fleet {f} (another agent holds its liveliness token "
                    f"{keys.alive(f, me)}): refusing to start a second agent with the same id")
            bus.declare_token(keys.alive(f, me))
            bus.watch_liveliness(keys.alive_all(f))
            if driver is None:
                driver = make_driver(self.fleet.driver_of(me), bus, self.fleet, me)
            if driver is not None:  # execute the list (else: plan, hold contracts, never move)
                self.executor = make_executor(self.fleet, self.me.id, self.bidder, driver, self.next_id, bus.wake,
                                              self.journal_path, self.members.positions_of_others)
        except BaseException:
            self.close()  # a session left open hangs the process at exit (ZENOH.md pitfall 1)
            raise
        self.members.opened(self.clock(), self._my_caps)
        if self.journal.recovering:
            self.recovering_until = self.clock() + RECOVER_S
        log.info("agent %s up in fleet %s: listening on %s, %d peers configured, %d contracts from the journal",
                 me, f, self.me.listen, len(self.fleet.robots) - 1 + (self.fleet.twin.listen is not None),
                 len(self.bidder.held))
        return bus

    def close(self) -> None:
        self.improvement.improver.close()
        if self.bus is not None:
            self.desk.report()  # (one line per tendered order; then the transport's, for the benchmarks)
            log.info("STATS transport sent=%d dropped=%d bad_in=%d faults=%d refused=%d", self.bus.sent,
                     self.bus.dropped, sum(self.intake.bad.values()), sum(self.faults.values()),
                     self.intake.refusals.total)
            if self._own_bus:
                self.bus.close()
            self.bus = None
            self._own_bus = False

    def _my_caps(self) -> Capabilities:
        # position: where this robot's open list starts (it moves as contracts complete)
        return Capabilities(sender=self.me.id, msg_id=self.next_id(), robot=self.me.id,
                            capabilities=dict(self.me.capabilities), speed=self.me.speed,
                            speed_loaded=self.me.speed_loaded, position=self.bidder.robot.start,
                            sees=self.members.sees(MAX_SEES),
                            soc=soc_of(None if self.executor is None else self.executor.driver))

    def _send(self, out: list[Send]) -> None:
        assert self.bus is not None
        f, me = self.fleet.name, self.me.id
        encoded: dict[int, bytes] = {}  # a call for bids to ten bidders is stamped and encoded once
        for item in out:
            if item.dest == "news":
                key = keys.news(f, me, item.target)
            elif item.dest == "inbox":
                key = keys.inbox(f, me, item.target)
            else:  # a reply about an order: to its tenderer's inbox only, not to every peer (issue 10)
                tenderer = self.authority.reply_to(item.target)
                if not tenderer:
                    self.faults["reply.no_tenderer"] += 1
                    continue
                key = keys.inbox(f, me, tenderer)
            msg = item.msg
            if isinstance(msg, CallForBids):
                msg = self.book.named(msg, item.target)  # every peer holds the order: its jobs by name
            data = encoded.get(id(msg))
            if data is None:  # (one sequence number for all its receivers: each sees it once)
                data = encoded[id(msg)] = encode(self.sequencer.stamp(msg))
            self.bus.put(key, data)

    # --- the loop -----------------------------------------------------------------------

    def _guard(self, kind: str, fn: Callable[..., R], *args: object) -> R | None:
        """Run ``fn(*args)``; a failure is counted in :attr:`faults` and logged once per kind."""
        try:
            return fn(*args)
        except Exception:
            self.faults[kind] += 1
            if self.faults[kind] == 1:
                log.exception("%s failed (counted, logged once; the robot goes on)", kind)
            return None

    def _announce(self) -> None:
        assert self.bus is not None
        caps = self.members.caps[self.me.id] = self._my_caps()
        self.bus.put(keys.caps(self.fleet.name, self.me.id), encode(self.sequencer.stamp(caps)))

    def step(self, timeout: float = STEP_TIMEOUT_S) -> None:
        """Handle what arrived (up to :data:`MAX_EVENTS_PER_STEP`), then advance every timer.

        Time is read only through :attr:`clock`.
        """
        bus = self.bus
        assert bus is not None
        now = self.clock()
        if now >= self._next_announce:
            self._next_announce = now + self.timing.announce_s
            self._guard("announce", self._announce)
        try:
            event: BusEvent | None = bus.events.get(timeout=timeout)
        except queue.Empty:
            event = None
        handled = 0
        self._batch_at = self.clock()  # what is queued now arrived by now: pricing counts its budget from here
        while event is not None and handled < MAX_EVENTS_PER_STEP:
            if bus.pauses != self._pauses:  # checked before each event: the old session's leavings go unread
                self._guard("resume", self._resumed, self.clock())
                if event.kind in ("alive", "gone"):
                    event = None  # (it came from the session just closed)
            if event is not None:
                self._guard("event", self._on_event, event, self.clock())  # the last line of defence
            handled += 1
            if handled == MAX_EVENTS_PER_STEP:
                break  # (the rest wait for the next step; `event` stays set: busy, no tidy now)
            try:
                event = bus.events.get_nowait()
            except queue.Empty:
                event = None
        now = self.clock()
        # idle: a list of insertions is tidied once the auction leaves it time
        if event is None and self.bidder.untidy_at is not None \
                and self._guard("tidy", self.bidder.tidy_if_quiet, now, TIDY_QUIET_S):
            self.members.caps[self.me.id] = self._my_caps()
        if bus.pauses != self._pauses:
            self._guard("resume", self._resumed, now)
        if self.members.rebuild_due(now):
            self._guard("resync", self._resynced, now)
        self.intake.tick(now)
        self.members.check_isolation(now)
        for q in self.queries.expired(now):  # no "reply_done": finish with what came back
            self._guard(f"query.{q.purpose}", self._finish_query, q, now)
        if self.executor is not None:
            self._guard("executor.tick", self._tick_executor, now)
        if self.improvement.searching:
            for order_id, routes in self._guard("improve.poll", self.improvement.improver.done, now) or []:
                for why in self.improvement.failures():  # (counted first: the step below may fail too)
                    self.faults["improve.worker"] += 1
                    log.warning("order %s: the improvement search failed (%s); the plan stays as it is", order_id, why)
                self._guard("improve", self.desk.improved, order_id, routes, self.clock())
        self.desk.tick(now)
        if now >= self._next_prune:
            self._next_prune = now + PRUNE_EVERY_S
            self._guard("prune", self._prune, now)
        self._guard("resubmit", self.resubmission.tick, now, self.book.tenders)
        for robot in self.members.to_probe(now, lambda r: self.queries.asking("probe", r)):
            self._guard("probe", self._start_query, "probe", robot, now)
        if now >= self._next_audit:
            self._next_audit = now + AUDIT_EVERY_S
            if self.desk.auditing():
                self._guard("audit", self._start_query, "audit", "*", now)
        snapshot = (self.bidder.version, len(self.book.tenders), tuple(sorted(self.bidder.credit.items())),
                    self.bidder.executing, self.intake.bad_in.total, self.intake.refusals.total,
                    self.members.isolated, self.recovering, bus.overflow, self.journal.write_problem,
                    sum(n for k, n in self.faults.items() if not k.startswith("contracts")))  # (not its own: a loop)
        if self._guard("contracts", self.answer.refresh, snapshot, self._contracts):
            self.faults["contracts.size"] += 1

    def _contracts(self) -> Contracts:
        """This robot's contracts answer, with what an operator's ``status`` shows beside."""
        assert self.bus is not None
        return msgspec.structs.replace(
            self.bidder.contracts(sorted(self.book.tenders)), bad_in=self.intake.bad_in.by_key(),
            refused=self.intake.refusals.by_key(), isolated=self.members.isolated,
            journal=(self.journal.write_problem or self.journal.problem or "")[:400], recovering=self.recovering,
            queue_dropped=self.bus.overflow,
            faults=dict(self.faults.most_common(64)))

    def _tick_executor(self, now: float) -> None:
        assert self.executor is not None
        before = self.bidder.version
        self.executor.hold = self.recovering  # reconciling: what it holds may be another's by now
        self._send(self.executor.tick(now))
        if self.bidder.version != before:
            self.members.caps[self.me.id] = self._my_caps()
            self._next_announce = 0.0  # the tenderers should price from where we are now

    def _on_event(self, event: BusEvent, now: float) -> None:
        if event.kind == "wake":  # a driver completion: the executor picks it up in step()
            return
        if event.kind in ("alive", "gone"):
            robot = keys.robot_of(event.key)
            if robot is not None:
                self._guard("membership", self._membership, robot, event.kind == "alive", now)
            return
        if event.kind in ("reply", "reply_done"):
            self._guard("query.reply", self._on_reply, event, now)
            return
        msg = self.intake.admit(event, now)
        if msg is None:
            return
        try:
            self._dispatch(msg, now)
        except Exception:  # a role bug must not take the robot down; count and go on
            kind = type(msg).__name__
            self.intake.count_sender(msg.sender, kind)
            self.faults[f"handler.{kind}"] += 1
            if self.faults[f"handler.{kind}"] == 1:  # a bug, not an attack: its traceback, once per kind
                log.exception("handler failed for %s from %s on %s (counted in faults, logged once per kind)",
                              kind, msg.sender, event.key)

    def _on_reply(self, event: BusEvent, now: float) -> None:
        if event.kind == "reply_done":
            q = self.queries.done(event.tag)
            if q is not None:
                self._guard(f"query.{q.purpose}", self._finish_query, q, now)
        elif event.tag in self.queries.in_flight:  # (a late reply: that query already ended, not decoded)
            reply = self.intake.decode_keyed(event, now)
            if reply is not None:
                self.queries.reply(event.tag, reply, self.members.live)

    @property
    def recovering(self) -> bool:
        if self.recovering_until is None:
            return False
        if self.clock() < self.recovering_until:
            return True
        self.recovering_until = None
        log.warning("recovered: taking new work again (%d contracts held after reconciling)", len(self.bidder.held))
        return False

    # --- membership: the view changed ---------------------------------------------------------

    def _membership(self, robot: str, alive: bool, now: float) -> None:
        if alive:
            joined = self.members.joined(robot)
            if joined.new:
                self.intake.replays.restarted(robot)  # a new life may be numbered below the old one
                self._next_announce = 0.0  # let the newcomer learn our capabilities (and feeders what we see)
                for tender in self.book.tenders.values():  # and the truth about our orders: a
                    tender.changed_at = now  # restarted robot drops what is no longer its own
            if joined.first_peer:
                self.succession.elect_held_back(now)
            return
        if not self.members.left(robot):
            return
        self._next_announce = 0.0  # what we see changed: say so at once
        for tender in self.book.tenders.values():
            tender.on_robot_lost(robot, now)
        self.succession.robot_left(robot, now)

    def _resumed(self, now: float, paused: bool = True) -> None:
        """This process did not run for longer than its lease (the bus's pause watch says so),
        or its view of who is live is stale (BLIND, MUTE: runtime/membership.py).

        Its peers may have closed its links and given its jobs to others (or taken its orders
        over); its own session may keep a view in which every peer is gone for good
        (Bus.reopen).  So: a new session, no new work for RECOVER_S (the tenderers' states and
        audits take back what was re-awarded), and no take-over until the live set is rebuilt.
        """
        assert self.bus is not None
        self._pauses = self.bus.pauses
        lease_s = self.fleet.zenoh.lease_ms / 1000
        why = f"this process did not run for {self.bus.last_pause_s:.1f} s (lease {lease_s:.1f} s): its links " \
              "lapsed" if paused else "its liveliness view is stale"
        log.warning("RESUMED: %s; opening its session again, re-checking who is live, taking no new work for %.0f s "
                    "(%d contracts held)", why, RECOVER_S, len(self.bidder.held))
        try:
            self.bus.reopen()
        except TendernetError as exc:  # no session: nothing this robot says reaches anyone
            self.broken = f"robot {self.me.id}: its Zenoh session could not be opened again ({exc})"
            log.error("%s: stopping", self.broken)
            return
        self.members.rebuild(now, lease_s)
        self.recovering_until = max(self.recovering_until or now, now + RECOVER_S)
        self._next_announce = 0.0

    def _resynced(self, now: float) -> None:
        """The new session had its time: whoever was not seen again is gone; orders whose
        tenderer is not live are elected again over the rebuilt live set."""
        for robot in self.members.rebuilt():
            self._membership(robot, False, now)
        log.info("live again after the pause: %s", ", ".join(sorted(self.members.live)))
        self.succession.reelect(now)

    # --- contract queries (never blocking the loop) ---------------------------------------

    def _start_query(self, purpose: Purpose, order_id: str, now: float) -> None:
        """Ask every robot (a ``probe``: the robot ``order_id`` names) for its contracts."""
        assert self.bus is not None
        selector, tag = self.queries.start(purpose, order_id, now)
        self.bus.query_async(selector, tag, QUERY_TIMEOUT_S)

    def _finish_query(self, q: PendingQuery, now: float) -> None:
        lists = dict(q.replies)
        lists[self.me.id] = self.bidder.contracts()  # our own list, as it is now
        if q.purpose == "probe":
            if self.members.probed(q.order_id, q.order_id in q.replies, now):
                self._resumed(now, paused=False)
        elif q.purpose == "improve":
            self.desk.improve(q.order_id, lists, lambda: int(self.bidder.rng.integers(2**62)), now)
        elif q.purpose == "audit":
            self.desk.audit(lists, now)
        else:
            self.succession.take_over(q.order_id, lists, now)

    def _new_tender(self, order: Order, held: dict[str, str], epoch: int) -> Tender:
        return OrderTender.take_over(order, self.me.id, held, self.next_id, timing=self.timing,
                                     credit_params=self.credit_params, epoch=epoch, objective=self.fleet.objective)

    def _warm(self) -> None:
        self._guard("improve.warm", self.improvement.improver.warm)

    def _resubmitted(self, order: Order) -> None:
        assert self.bus is not None
        again = msgspec.structs.replace(order, sender=self.me.id, msg_id=self.next_id())
        self.bus.put(keys.order(self.fleet.name, self.me.id, order.order_id), encode(self.sequencer.stamp(again)))

    def _prune(self, now: float) -> None:
        """Forget finished orders (runtime/orderbook.py: retention)."""
        holding = {h.order_id for h in self.bidder.held}
        searching = self.improvement.searching
        for order_id in self.book.due(now, holding, lambda o: self.queries.asking("improve", o) or o in searching,
                                      lambda o: self.queries.asking("take_over", o)):
            self.book.forget(order_id)
            if not self.bidder.holds_any(order_id):
                self.bidder.forget_order(order_id)
        self.book.drop_orphans(holding | {h.order_id for h in self.bidder.completed})

    # --- messages -----------------------------------------------------------------------------

    def _dispatch(self, msg: Msg, now: float) -> None:
        if not self.intake.authorized(msg, self.bidder.held):
            return
        order_id: str | None = getattr(msg, "order_id", None)
        if order_id is not None:
            self.book.heard(order_id, now)
        match msg:
            case Capabilities() if msg.robot == self.me.id and not msg.msg_id.startswith(self._id_prefix):
                if self.members.namesake(msg, self._seq_start):  # another process speaks as this robot
                    self.duplicate_of = msg.msg_id[:64]
                elif not self.faults["namesake"]:
                    self.faults["namesake"] += 1  # (a later namesake: shown in status until it stops)
            case Capabilities():
                if self.members.announced_by(msg, now):
                    self._resumed(now, paused=False)
            case Order():
                self._on_order(msg, now)
            case OrderState():
                if self.book.knows(msg.order_id) or self.bidder.holds_any(msg.order_id):
                    # (only orders this robot knows: a stream of states for invented orders grows nothing)
                    self.succession.stated(msg, now)
                self.resubmission.stated(msg.order_id)  # some tenderer states it: not submitted again
                self.bids.on_message(msg, now, self.recovering, self._batch_at)
            case Bid() | NoBid() | Confirm() | Decline() | Result() | Progress():
                self.desk.on_answer(msg, self.members.fleet_ids, now)
            case CallForBids() | Award() | Cancel() | Awarded() | CreditUpdate():
                self.bids.on_message(msg, now, self.recovering, self._batch_at)

    def _on_order(self, order: Order, now: float) -> None:
        if self.book.knows(order.order_id) or order.order_id in self.book.forgotten:
            return  # duplicate (the feeder repeats until the order is taken), or finished and forgotten
        if not self.intake.order_allowed(order, now):
            return
        self.book.add(order, now)
        if not self.members.met_peer and self.members.peers:
            # alone since start although the fleet file lists peers: a misconfiguration or a
            # cut, not a fleet of one; tendering now would be split brain (runtime/membership.py)
            log.info("order %s held back: no peer reached yet", order.order_id)
            return
        self.succession.elect(order, self.clock())

    def run(self, stop: StopFlag | None = None, max_s: float | None = None) -> None:
        """Run until ``stop.is_set()`` (a threading/multiprocessing Event) or ``max_s``."""
        t0 = self.clock()
        self.open()
        try:
            while not (stop is not None and stop.is_set()):
                if max_s is not None and self.clock() - t0 > max_s:
                    break
                self.step()
                if self.broken is not None:
                    raise TendernetError(self.broken)
                if self.duplicate_of is not None:
                    raise DuplicateIdentity(f"robot {self.me.id} is already live in fleet {self.fleet.name} "
                                            f"(an agent started earlier announces as it, message "
                                            f"{self.duplicate_of}): this second agent stops")
        finally:
            self.close()


def make_bidder(fleet: FleetConfig, robot: str, seed: int, journal: Journal, next_id: Callable[[], str],
                credit_params: CreditParams) -> Bidder:
    """The robot's bidder, its list restored from the journal, its prices as the fleet file sets them."""
    me = fleet.robot(robot)
    bidder = Bidder(RobotSpec(me.id, (me.start[0], me.start[1]), me.speed, dict(me.capabilities), me.speed_loaded),
                    fleet.metric, np.random.default_rng(seed), GAParams(), next_id=next_id,
                    credit_params=credit_params, on_change=journal.save, objective=fleet.objective)
    bidder.held = journal.load()
    if fleet.twin.listen is not None and fleet.twin.price_by_layout:
        # price what the twin will drive: paths around shelves (one cached roadmap per layout, radius)
        bidder.cost_fn = travel_costs(fleet.metric, fleet.twin.layout, me.radius)
    t = fleet.timing
    # a bid must beat the round's deadline; the fleet file may bound the GA's re-ordering further
    bidder.pricing_budget_s = t.bid_deadline_s / 2 if t.pricing_budget_s is None else t.pricing_budget_s
    return bidder


def open_bus(fleet: FleetConfig, robot: str, extra_connect: list[str], drop: float, seed: int) -> Bus:
    """A robot's own Zenoh session: listening where its fleet file says, dialling every peer
    and the twin, secured if the fleet is, watching for pauses past its lease."""
    me = fleet.robot(robot)
    others = [r.listen for r in fleet.robots if r.id != robot]
    if fleet.twin.listen is not None:
        others.append(fleet.twin.listen)
    cfg = peer_config([me.listen], others + fleet.zenoh.connect + extra_connect, fleet.zenoh.lease_ms,
                      fleet.zenoh.config_file, security.zenoh_security(fleet, robot))  # None: not a secured fleet
    return Bus(cfg, drop=drop, seed=seed, pause_s=fleet.zenoh.lease_ms / 1000).open()


def make_executor(fleet: FleetConfig, robot: str, bidder: Bidder, driver: Driver, next_id: Callable[[], str],
                  wake: Callable[[], None], journal_path: Path | None,
                  taken: Callable[[], Sequence[tuple[float, float]]]) -> Executor:
    """What executes the robot's list on its driver; ``taken``: where the other live robots are
    (the chargers they are likely to take, for the battery's trips)."""
    steps = None if journal_path is None else journal_path.with_name(
        journal_path.name + ".steps")  # how far it got inside a job (roles/steplog.py)
    power = attach_battery(fleet, fleet.robot(robot), bidder, driver, next_id, taken=taken)  # [battery]
    return Executor(bidder, driver, next_id, wake=wake, steplog=StepLog(steps), recharger=power)
