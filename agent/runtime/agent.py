"""One robot's agent process: a bidder always, the tenderer of the orders it is elected for.

A single thread runs everything: Zenoh callbacks enqueue events, :meth:`Agent.step`
takes them off, hands them to the pure roles and sends what the roles return.  Nothing
can raise out of this loop: an undecodable or invalid message is counted per key
expression it arrived on (what a sender cannot forge, unlike the sender a payload
names) and logged with rate limits (:mod:`tendernet.protocol.badlog`); the counts
travel in the robot's ``Contracts`` answer.  Every event is handled under a guard, and
every other thing the loop runs (timers, the
improvement step, a take-over, the executor, query replies, membership) is guarded
the same way: a failure is counted in :attr:`Agent.faults` and logged once per kind,
with its traceback, and the robot goes on.

The loop never blocks on the network: the contract lists an improvement step or a
take-over needs are asked for with :meth:`Bus.query_async`; the replies come back as
events tagged with the query, and the work continues when the last one (``reply_done``)
arrives or the query's own deadline passes.

Finished orders are forgotten after a retention period (:data:`FINISHED_RETENTION_S`,
:data:`ORDER_RETENTION_S`), and only the last :data:`~tendernet.agent.roles.bidder.COMPLETED_KEPT`
completed contracts are kept, so a long-lived fleet does not grow without bound.

Testability seam: ``Agent(..., clock=...)`` is the only source of time of
:meth:`Agent.step`, and ``Agent.open(bus=..., driver=...)`` takes an already open bus
(anything with the :class:`~tendernet.protocol.bus.Bus` methods) and a driver instead of
opening a Zenoh session and building the fleet file's driver.
"""

from __future__ import annotations

import itertools
import logging
import queue
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar, Literal

import msgspec
import numpy as np

from tendernet.agent.costs import travel_costs
from tendernet.agent.drivers.base import Driver
from tendernet.agent.drivers.factory import make_driver
from tendernet.agent.planning.credit import CreditParams
from tendernet.agent.planning.ga import GAParams
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.election import Claim, outranks, tenderer_of
from tendernet.agent.roles.executor import Executor
from tendernet.agent.roles.improve import (
    TransferSearch,
    improves_on,
    planned_lists,
    search_key,
    transfer_search,
    transfers_of,
)
from tendernet.agent.roles.send import Send
from tendernet.agent.roles.steplog import StepLog
from tendernet.agent.roles.tenderer import OrderTender, Timing
from tendernet.agent.runtime.improver import Improver, InlineImprover, ProcessImprover
from tendernet.agent.runtime.journal import Journal
from tendernet.agent.runtime.limits import TokenBuckets
from tendernet.agent.runtime.power import attach_battery, soc_of
from tendernet.protocol import keys, security
from tendernet.protocol.badlog import BadMessages
from tendernet.protocol.bus import Bus, BusEvent, peer_config
from tendernet.protocol.errors import TendernetError
from tendernet.protocol.fleet import FleetConfig
from tendernet.protocol.messages import (
    MAX_MESSAGE_BYTES,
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
    JobSpec,
    Msg,
    NoBid,
    Order,
    OrderState,
    Progress,
    Result,
    WireError,
    decode,
    encode,
    kind_of,
    peek_order,
)
from tendernet.protocol.replay import ReplayWindow, Sequencer

log = logging.getLogger("tendernet.agent")


class DuplicateIdentity(TendernetError):
    """Another live agent already speaks as this robot: a second one is refused (issue 8)."""


# A contracts query waits this long for the last live robot: loopback answers in
# milliseconds, a frozen peer is only noticed after the lease; the query is asynchronous,
# so the loop goes on answering calls for bids meanwhile.
QUERY_TIMEOUT_S = 1.0
QUERY_GRACE_S = 0.5  # a query with no "reply_done" this long after its timeout ends with what it has
# An award priced by insertion alone leaves the list untidied until no award came this long
# (the auction's rounds follow each other within ~0.1 s; a tidy in between would delay them)
TIDY_QUIET_S = 0.5
STEP_TIMEOUT_S = 0.02  # a step waits this long for the first event: timers run at >= 50 Hz when idle
# Events handled per step before the timers run: a flood of messages cannot starve the
# tenderers' deadlines (bid 0.5 s, confirm 0.3 s on loopback), and 500 decode in ~10 ms.
MAX_EVENTS_PER_STEP = 500
STATE_EVERY_S = 1.0  # how often a tenderer repeats its orders' state (it heals lost cancels and news)
# A tendered order whose jobs are all done is forgotten this long after: late repeats of
# its results and the bidders' last state questions are over by then.
FINISHED_RETENTION_S = 60.0
# A robot that is not an order's tenderer and holds nothing open of it forgets the order
# this long after it last heard of it (it only needed it for a take-over).
ORDER_RETENTION_S = 600.0
PRUNE_EVERY_S = 1.0  # how often the retention rules are applied
MAX_FORGOTTEN = 10_000  # ids of forgotten orders remembered, so a late repeat of an Order is not tendered again
MAX_SEES = 1024  # Capabilities.sees is bounded on the wire (protocol/messages.py)
MAX_BAD_SENDERS = 256  # distinct claimed senders counted in Agent.bad; the rest under ("*", "*")
# An agent whose fleet file names other robots and that has seen none of them this long
# after joining is misconfigured or cut off (wrong endpoints, a certificate whose
# subjectAltName is not the dialled address, an ACL that filters it): it says so and does
# not tender alone (issue 9: the secure setup used to fail silently, as split brain).
ISOLATION_WARN_S = 10.0
# Per-sender limits (runtime/limits.py).  New orders: a feeder submitting a shift's orders
# at once (issue 11: 200) fits the burst; a flood of invented ones is held to the rate.
ORDER_RATE, ORDER_BURST = 20.0, 500.0
# Calls for bids on an order this robot never received: legitimate only when the Order
# itself was lost (the feeder repeats it), so a few are priced and the rest answered "busy".
UNKNOWN_CFP_RATE, UNKNOWN_CFP_BURST = 1.0, 5.0
# Keys on which only a live robot speaks (to one robot, to a tenderer, a tenderer's news):
# a message there from a sender with no liveliness token is dropped before decoding, so a
# storm from a peer outside the membership costs a string split per message.
ROBOT_ONLY = frozenset({"to", "news"})
# A robot whose journal and its previous generation were both unusable takes no new work
# for this long after joining: the tenderers see (in its contracts answer) that it lost
# its list, re-tender what they believed it held, and their states reach it.
RECOVER_S = 6.0
# A robot resumed after a pause of its process longer than its lease (SIGSTOP, a stalled
# computer) opens its Zenoh session again (Bus.reopen) and, for this long, takes no order
# over and elects no tenderer: its view of who is live is rebuilt from the new session's
# tokens, and a robot not seen again in this time is taken as gone (it died meanwhile).
RESYNC_S = 2.0
# A robot of the fleet file this robot believes gone, but whose announcements keep coming
# for this long, proves this robot's liveliness view stale (a healed link can leave it so,
# like a pause: see Bus.reopen): it opens its session again as after a pause, at most once
# per BLIND_REOPEN_EVERY_S.  Announcements come every announce_s (2 s) and at once on a change.
BLIND_S = 3.0
BLIND_REOPEN_EVERY_S = 10.0
# The other way round: a robot whose token is still seen here but which has not announced
# itself for this many announcement periods is asked for its contracts, directly (a query is
# not lost to message drops); no answer means the link to it is dead although this session
# keeps its token (Zenoh 1.10.2 after a healed split, partition-half: one side closed the
# link, the other kept it and the peer's token, and the doubled jobs the two sides held were
# invisible to the tenderer's audits for good).  This robot then opens its session again: a
# new session dials new links.  Rate-limited with the BLIND reopen.
MUTE_ANNOUNCES = 3

Purpose = Literal["improve", "take_over", "audit", "probe"]
# How often a tenderer with open jobs checks its orders against what the robots hold
# (OrderTender.reconcile: a discrepancy is repaired when two audits in a row find it, so
# a robot that lost its list has its jobs re-tendered within about two periods).
AUDIT_EVERY_S = 2.0
# The improvement step's search runs in a worker process (runtime/improver.py) for at most
# this long of processor time (and twice it of wall time), plus this much per job of the
# order; the best plan found by then is the one transferred.  Measured at 10 robots x 200
# jobs in-process from the auction's plan: +4.1 % of the makespan after 1 s, -1.6 % after
# 2 s, -1.8 % after 3 s and no further (vs the planner's 31.17).
IMPROVE_BUDGET_S, IMPROVE_BUDGET_PER_JOB_S, IMPROVE_BUDGET_MAX_S = 1.0, 0.01, 6.0
# A restarted robot submits the orders it tendered again this often, at most this many times,
# until some tenderer states each (the fleet may take a few seconds to link up after a restart)
RESUBMIT_EVERY_S, RESUBMIT_TRIES = 1.0, 30


@dataclass
class _PendingQuery:
    """A contracts query in flight: what it is for, until when, and what has come back."""

    purpose: Purpose
    order_id: str
    deadline: float
    replies: dict[str, Contracts] = field(default_factory=dict)


@dataclass
class Agent:
    STATE_EVERY_S: ClassVar[float] = STATE_EVERY_S  # the module constant, under its old name

    fleet: FleetConfig
    robot_id: str
    journal_path: Path | None = None
    drop: float = 0.0
    seed: int = 0
    extra_connect: list[str] = field(default_factory=list)
    clock: Callable[[], float] = time.monotonic  # the only time source of step() and its timers
    # where the improvement step's search runs; None: a worker process when this agent opens
    # its own Zenoh session, else (a bus handed in, e.g. a fake network) inline, in the loop
    improver: Improver | None = None

    def __post_init__(self) -> None:
        me = self.fleet.robot(self.robot_id)
        self.me = me
        boot = f"{int(time.time() * 1000) % 10**9:09d}"
        counter = itertools.count()
        self._id_prefix = f"{me.id}.{boot}."  # what tells this process's messages from a namesake's
        self.next_id = lambda: f"{self._id_prefix}{next(counter)}"
        self.journal = Journal(self.journal_path, me.id)
        # the fleet file's credit section, as the roles' parameter object (validated there)
        self.credit_params = CreditParams(**msgspec.structs.asdict(self.fleet.credit))
        self.bidder = Bidder(RobotSpec(me.id, tuple(me.start), me.speed, dict(me.capabilities),
                                       me.speed_loaded), self.fleet.metric,
                             np.random.default_rng(self.seed), GAParams(), next_id=self.next_id,
                             credit_params=self.credit_params,
                             on_change=self.journal.save, objective=self.fleet.objective)
        self.bidder.held = self.journal.load()
        self.recovering_until: float | None = None  # set at open() when the journal was lost
        # orders this robot tendered before it restarted: submitted again (as a feeder would)
        # until a tenderer of the present fleet states them; see _resubmit
        self._resubmit: dict[str, Order] = dict(self.journal.orders)
        self._resubmit_tries = 0
        self._next_resubmit = 0.0
        self._stated: set[str] = set()  # orders whose state some tenderer has sent
        self.cost_fn = None
        if self.fleet.twin.listen is not None and self.fleet.twin.price_by_layout:
            # price what the twin will drive: paths around shelves (one cached roadmap per layout, radius)
            self.cost_fn = travel_costs(self.fleet.metric, self.fleet.twin.layout, me.radius)
            self.bidder.cost_fn = self.cost_fn
        t = self.fleet.timing
        # a bid must beat the round's deadline; the fleet file may bound the GA's re-ordering further
        self.bidder.pricing_budget_s = t.bid_deadline_s / 2 if t.pricing_budget_s is None else t.pricing_budget_s
        self.timing = Timing(bid_deadline_s=t.bid_deadline_s, confirm_deadline_s=t.confirm_deadline_s,
                             award_retries=t.award_retries, awards_per_round=t.awards_per_round)
        self.live: set[str] = set()
        self._fleet_ids = {r.id for r in self.fleet.robots}
        self.caps: dict[str, Capabilities] = {}
        self.orders: dict[str, Order] = {}
        self.claimed_by: dict[str, str] = {}  # order -> the tenderer this peer believes in
        self.tenders: dict[str, OrderTender] = {}
        # undecodable or failing messages per (claimed sender, kind), as before; bounded, as the
        # sender is whatever a payload claims.  Logging and the counts an operator sees use
        # bad_in, keyed on the key expression a message arrived on.
        self.bad: Counter[tuple[str, str]] = Counter()
        self.bad_in = BadMessages(log)
        # well-formed messages beyond their sender's authority, per (key expression, kind), rate-limited
        self.refusals = BadMessages(log, what="refusing a message beyond its sender's authority")
        self._event_key = ""  # the key the message being dispatched arrived on
        self._seq_start = time.time_ns()
        self.sequencer = Sequencer(self._seq_start)  # stamps what this robot sends (protocol/replay.py)
        self.duplicate_of: str | None = None  # set when an older agent speaks as this robot: run() ends
        self.broken: str | None = None  # set when its session could not be opened again: run() ends
        self.replays = ReplayWindow()  # drops replays and duplicates of what others sent
        self.met_peer = False  # has this robot ever seen another robot's token?
        self.isolated = False  # ... and has it said it cannot reach any (see ISOLATION_WARN_S)
        self._opened_at: float | None = None
        self.order_limit = TokenBuckets(ORDER_RATE, ORDER_BURST)
        self.unknown_cfp_limit = TokenBuckets(UNKNOWN_CFP_RATE, UNKNOWN_CFP_BURST)
        self.faults: Counter[str] = Counter()  # failures of the loop's own work, per kind (see _guard)
        self._queries: dict[str, _PendingQuery] = {}  # tag -> contracts query in flight
        self._query_n = 0
        self._heard: dict[str, float] = {}  # order -> when this robot last heard of it
        self._finished_since: dict[str, float] = {}  # tendered order -> since when all its jobs are done
        self._forgotten: dict[str, None] = {}  # pruned order ids, oldest first (bounded)
        self._next_prune = 0.0
        self._next_audit = 0.0
        self._successions: set[str] = set()  # orders this robot takes over from a tenderer that left
        self.claims: dict[str, Claim] = {}  # order -> the best claim to tender it heard (see _outranks)
        self._own_bus = False
        self._batch_at = 0.0  # when the step's batch of events began (see step)
        self._said_settled: set[str] = set()  # tendered orders whose settled state was published
        self._improving: dict[str, tuple[TransferSearch, dict[str, str], float]] = {}  # order -> search in flight
        # (order, job) -> (tenderer, sequence number) of the award this robot last confirmed: an
        # order state that tenderer stamped before it is older than the award, and must not take
        # the job away (states and awards arrive on different subscriptions, so out of order)
        self._award_seq: dict[tuple[str, str], tuple[str, int]] = {}
        # calls for bids name the pool's jobs (CallForBids.pool_ids) except to these robots of an
        # order, which said they do not hold it; the last call so shortened; orders' jobs by id
        self._full_pool_to: dict[str, set[str]] = {}
        self._named_cfp: tuple[CallForBids, CallForBids] | None = None
        self._order_jobs: dict[str, tuple[Order, dict[str, JobSpec]]] = {}
        self._contracts_bytes = encode(self.bidder.contracts())
        self._pauses = 0  # pauses of this process past its lease that the bus reported (see _resumed)
        self._resync: tuple[float, set[str]] | None = None  # after a pause: (until, robots seen alive since)
        self._heard_unlive: dict[str, float] = {}  # robot/boot believed gone -> its first announcement since
        # live peer -> when it last announced itself (only peers that did: a silence is a change)
        self._announced: dict[str, float] = {}
        self._blind_reopen_at = -BLIND_REOPEN_EVERY_S
        self._next_announce = 0.0
        self._next_state = 0.0
        self._snapshot: tuple = ()
        self.executor: Executor | None = None
        self.bus: Bus | None = None  # or any object with the Bus methods (Agent.open(bus=...))

    # --- wiring -----------------------------------------------------------------------

    def open(self, bus: Bus | None = None, driver: Driver | None = None) -> Bus:
        """Join the fleet: declare keys, the contracts queryable, the token; build the executor.

        ``bus``: an open bus to use (this agent will not close it) instead of opening a
        Zenoh session; ``driver``: the driver to execute with instead of the fleet file's.
        """
        others = [r.listen for r in self.fleet.robots if r.id != self.me.id]
        if self.fleet.twin.listen is not None:
            others.append(self.fleet.twin.listen)
        if bus is None:
            cfg = peer_config([self.me.listen], others + self.fleet.zenoh.connect + self.extra_connect,
                              self.fleet.zenoh.lease_ms, self.fleet.zenoh.config_file,
                              security.zenoh_security(self.fleet, self.me.id))  # None: not a secured fleet
            bus = Bus(cfg, drop=self.drop, seed=self.seed, pause_s=self.fleet.zenoh.lease_ms / 1000).open()
            self._own_bus = True
        if self.improver is None:
            self.improver = ProcessImprover() if self._own_bus else InlineImprover()
        self.bus = bus
        f, me = self.fleet.name, self.me.id
        try:
            for key in (keys.inbox_of(f, me), keys.order_all(f), keys.news_all(f), keys.caps_all(f)):
                bus.subscribe(key)
            bus.serve(keys.contracts(f, me), lambda: self._contracts_bytes)
            if bus.live_tokens(keys.alive(f, me)):  # a namesake already live (seen if already linked)
                raise DuplicateIdentity(
                    f"robot {me} is already live in fleet {f} (another agent holds its liveliness token "
                    f"{keys.alive(f, me)}): refusing to start a second agent with the same id")
            bus.declare_token(keys.alive(f, me))
            bus.watch_liveliness(keys.alive_all(f))
            if driver is None:
                driver = make_driver(self.fleet.driver_of(me), bus, self.fleet, me)
            if driver is not None:  # execute the list (else: plan, hold contracts, never move)
                steps = None if self.journal_path is None else self.journal_path.with_name(
                    self.journal_path.name + ".steps")  # how far it got inside a job (roles/steplog.py)
                power = attach_battery(self.fleet, self.me, self.bidder, driver, self.next_id,  # [battery]
                                       taken=lambda: [tuple(c.position) for r, c in list(self.caps.items())
                                                      if r != self.me.id and r in self.live])
                self.executor = Executor(self.bidder, driver, self.next_id, wake=bus.wake, steplog=StepLog(steps),
                                         recharger=power)
        except BaseException:
            self.close()  # a session left open hangs the process at exit (ZENOH.md pitfall 1)
            raise
        self.live.add(me)
        self.caps[me] = self._my_caps()
        self._opened_at = self.clock()
        if self.journal.recovering:
            self.recovering_until = self._opened_at + RECOVER_S
        log.info("agent %s up in fleet %s: listening on %s, %d peers configured, %d contracts from the journal",
                 me, f, self.me.listen, len(others), len(self.bidder.held))
        return bus

    def close(self) -> None:
        if self.improver is not None:
            self.improver.close()
        if self.bus is not None:
            self.report()
            if self._own_bus:
                self.bus.close()
            self.bus = None
            self._own_bus = False

    def report(self) -> None:
        """One summary line per tendered order and one for the transport (read by the benchmarks)."""
        for order_id, t in self.tenders.items():
            lat = np.array(t.latencies) if t.latencies else np.zeros(1)
            log.info("STATS order=%s awards=%d rounds=%d messages=%d latency_p50=%.4f latency_p99=%.4f",
                     order_id, t.awards, t.round, t.messages_out, np.percentile(lat, 50), np.percentile(lat, 99))
            # every award's latency and every job's time to settle (first round -> its last
            # confirmation), for bench-fleet's histograms
            log.info("STATS latencies order=%s ms=%s", order_id, ",".join(f"{1000 * x:.1f}" for x in t.latencies))
            zero = t.first_open if t.first_open is not None else 0.0
            log.info("STATS settle order=%s s=%s", order_id,
                     ",".join(f"{t.confirmed_at[j] - zero:.3f}" for j in sorted(t.assigned) if j in t.confirmed_at))
        if self.bus is not None:
            bad = sum(self.bad.values())
            log.info("STATS transport sent=%d dropped=%d bad_in=%d faults=%d refused=%d", getattr(self.bus, "sent", 0),
                     getattr(self.bus, "dropped", 0), bad, sum(self.faults.values()), self.refusals.total)

    def _my_caps(self) -> Capabilities:
        # position: where this robot's open list starts (it moves as contracts complete)
        return Capabilities(sender=self.me.id, msg_id=self.next_id(), robot=self.me.id,
                            capabilities=dict(self.me.capabilities), speed=self.me.speed,
                            speed_loaded=self.me.speed_loaded, position=tuple(self.bidder.robot.start),
                            sees=sorted(self.live)[:MAX_SEES],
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
                tenderer = self._reply_to(item.target)
                if not tenderer:
                    self.faults["reply.no_tenderer"] += 1
                    continue
                key = keys.inbox(f, me, tenderer)
            msg = item.msg
            if isinstance(msg, CallForBids) and msg.pool and item.target not in self._full_pool_to.get(
                    msg.order_id, ()):
                msg = self._named_pool(msg)  # every peer holds the order: its jobs by name
            data = encoded.get(id(msg))
            if data is None:  # (one sequence number for all its receivers: each sees it once)
                data = encoded[id(msg)] = encode(self.sequencer.stamp(msg))
            self.bus.put(key, data)

    def _named_pool(self, cfp: CallForBids) -> CallForBids:
        """``cfp`` with its pool by job names (CallForBids.pool_ids), made once per call."""
        if self._named_cfp is None or self._named_cfp[0] is not cfp:
            self._named_cfp = (cfp, msgspec.structs.replace(cfp, pool=[], pool_ids=[j.job_id for j in cfp.pool]))
        return self._named_cfp[1]

    def _resolved_pool(self, cfp: CallForBids) -> CallForBids | None:
        """A call for bids with its pool in full: named jobs looked up in the order this robot
        holds (None: it holds no such order, or the order has no job of one of the names)."""
        jobs = self._jobs_of(cfp.order_id)
        try:
            return None if jobs is None else msgspec.structs.replace(
                cfp, pool=[jobs[i] for i in cfp.pool_ids], pool_ids=[])
        except KeyError:  # (a held order's own names were checked in _refusal; this is the rest)
            return None

    def _jobs_of(self, order_id: str) -> dict[str, JobSpec] | None:
        """The jobs of an order this robot holds, by id (None: it holds no such order)."""
        order = self.orders.get(order_id)
        if order is None:
            return None
        jobs = self._order_jobs.get(order_id)
        if jobs is None or jobs[0] is not order:
            jobs = self._order_jobs[order_id] = (order, {j.job_id: j for j in order.jobs})
        return jobs[1]

    def _reply_to(self, order_id: str) -> str:
        """Who answers, confirmations and results about ``order_id`` go to: its tenderer as this
        robot believes (the one whose call or award it answered), else the one that awarded its contract."""
        return self._rightful(order_id) or next(
            (h.tenderer for h in (*self.bidder.held, *self.bidder.completed) if h.order_id == order_id), "")

    # --- the loop -----------------------------------------------------------------------

    def _guard(self, kind: str, fn: Callable[..., object], *args: object) -> object:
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
        self.caps[self.me.id] = self._my_caps()
        self.bus.put(keys.caps(self.fleet.name, self.me.id), encode(self.sequencer.stamp(self.caps[self.me.id])))

    def step(self, timeout: float = STEP_TIMEOUT_S) -> None:
        """Handle what arrived (up to a bounded batch), then advance every timer.

        Time is read only through :attr:`clock`.
        """
        assert self.bus is not None
        now = self.clock()
        if now >= self._next_announce:
            self._next_announce = now + self.fleet.timing.announce_s
            self._guard("announce", self._announce)
        try:
            event = self.bus.events.get(timeout=timeout)
        except queue.Empty:
            event = None
        handled = 0
        self._batch_at = self.clock()  # what is queued now arrived by now: pricing counts its budget from here
        while event is not None and handled < MAX_EVENTS_PER_STEP:
            if getattr(self.bus, "pauses", 0) != self._pauses:  # checked before each event: the
                self._guard("resume", self._resumed, self.clock())  # old session's leavings go unread
                if event.kind in ("alive", "gone"):
                    event = None  # (it came from the session just closed)
            if event is not None:
                self._guard("event", self._on_event, event, self.clock())  # the last line of defence
            handled += 1
            try:
                event = self.bus.events.get_nowait()
            except queue.Empty:
                event = None
        now = self.clock()
        # idle: a list of insertions is tidied once the auction leaves it time
        if event is None and self.bidder.untidy_at is not None \
                and self._guard("tidy", self.bidder.tidy_if_quiet, now, TIDY_QUIET_S):
            self.caps[self.me.id] = self._my_caps()
        if getattr(self.bus, "pauses", 0) != self._pauses:
            self._guard("resume", self._resumed, now)
        if self._resync is not None and now >= self._resync[0]:
            self._guard("resync", self._resynced, now)
        self.bad_in.tick(now)
        self.refusals.tick(now)
        if not self.met_peer and not self.isolated:
            self._check_isolation(now)
        for tag, q in list(self._queries.items()):
            if now >= q.deadline:  # no "reply_done": finish with what came back
                del self._queries[tag]
                self._guard(f"query.{q.purpose}", self._finish_query, q, now)
        if self.executor is not None:
            self._guard("executor.tick", self._tick_executor, now)
        if self._improving and self.improver is not None:
            for order_id, routes in self._guard("improve.poll", self.improver.done, now) or []:
                self._guard("improve", self._improved, order_id, routes, self.clock())
        live_caps = {r: c for r, c in self.caps.items() if r in self.live}
        publish_state = now >= self._next_state
        if publish_state:
            self._next_state = now + STATE_EVERY_S
        for order_id, tender in list(self.tenders.items()):
            self._guard("tender.tick", self._tick_tender, order_id, tender, live_caps, now, publish_state)
        if now >= self._next_prune:
            self._next_prune = now + PRUNE_EVERY_S
            self._guard("prune", self._prune, now)
        if self._resubmit and now >= self._next_resubmit:
            self._next_resubmit = now + RESUBMIT_EVERY_S
            self._guard("resubmit", self._resubmit_orders)
        self._check_mute(now)
        if now >= self._next_audit:
            self._next_audit = now + AUDIT_EVERY_S
            if any(t.open_jobs() for t in self.tenders.values()) and not self._querying("audit", "*"):
                self._guard("audit", self._start_query, "audit", "*", now)
        snapshot = (self.bidder.version, len(self.tenders), tuple(sorted(self.bidder.credit.items())),
                    self.bidder.executing, self.bad_in.total, self.refusals.total, self.isolated, self.recovering,
                    getattr(self.bus, "overflow", 0))
        if snapshot != self._snapshot:  # re-encode the queryable's answer only when it changed
            self._snapshot = snapshot
            self._guard("contracts", self._encode_contracts)

    def _encode_contracts(self) -> None:
        answer = msgspec.structs.replace(self.bidder.contracts(sorted(self.tenders)), bad_in=self.bad_in.by_key(),
                                         refused=self.refusals.by_key(), isolated=self.isolated,
                                         journal=(self.journal.problem or "")[:400], recovering=self.recovering,
                                         queue_dropped=getattr(self.bus, "overflow", 0))
        data = encode(answer)
        if len(data) > MAX_MESSAGE_BYTES and self.faults["contracts.size"] == 0:
            self.faults["contracts.size"] += 1
            log.warning("this robot's contracts answer is %d bytes, above what peers decode (%d): "
                        "improvement and take-over will miss it", len(data), MAX_MESSAGE_BYTES)
        self._contracts_bytes = data

    def _tick_executor(self, now: float) -> None:
        assert self.executor is not None
        before = self.bidder.version
        self.executor.hold = self.recovering  # reconciling: what it holds may be another's by now
        self._send(self.executor.tick(now))
        if self.bidder.version != before:
            self.caps[self.me.id] = self._my_caps()
            self._next_announce = 0.0  # the tenderers should price from where we are now

    def _tick_tender(self, order_id: str, tender: OrderTender, live_caps: dict[str, Capabilities], now: float,
                     publish_state: bool) -> None:
        self._send(tender.tick(now, live_caps, self.caps))
        if tender.wants_improvement() and not self._querying("improve", order_id) \
                and order_id not in self._improving:
            self._guard("improve", self._start_query, "improve", order_id, now)
        settled = tender.settled()
        if settled != (order_id in self._said_settled):
            # the plan just settled (or unsettled): say so now, not at the next repeat (up to
            # STATE_EVERY_S later): feeders and bench-fleet wait for it
            self._said_settled ^= {order_id}
            publish_state = publish_state or settled
        if publish_state and tender.state_worth_repeating(now):
            self._send([Send("news", order_id, tender.state())])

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
        parts = event.key.split("/", 5)
        if len(parts) > 4 and parts[4] in ROBOT_ONLY and parts[3] not in self.live:
            self.refusals.record(event.key, "(not decoded)", parts[3], "from a robot that is not live", now)
            return
        if len(parts) > 4 and parts[4] == "to" and not self._cfp_welcome(parts[3], event, now):
            return
        msg = self._decode_keyed(event, now)
        if msg is None:
            return
        if not self.replays.accept(msg.sender, msg.seq):
            return  # a duplicate or a replay: already handled once (counted in replays.dropped)
        try:
            self._dispatch(msg, now)
        except Exception:  # a role bug must not take the robot down; count and go on
            kind = type(msg).__name__
            self._count_sender(msg.sender, kind)
            self.faults[f"handler.{kind}"] += 1
            if self.faults[f"handler.{kind}"] == 1:  # a bug, not an attack: its traceback, once per kind
                log.exception("handler failed for %s from %s on %s (counted in faults, logged once per kind)",
                              kind, msg.sender, event.key)

    def _decode_keyed(self, event: BusEvent, now: float) -> Msg | None:
        """The message of ``event``, or None: undecodable (counted bad), or claiming another
        sender than its key names (refused: the key is what the fleet's ACL authenticates)."""
        try:
            msg = decode(event.payload)
        except WireError as exc:
            self._count_bad(event.key, event.payload, exc, now)
            return None
        self._event_key = event.key
        if keys.sender_of(event.key) != msg.sender:
            self._refuse(msg, f"claims to be from {msg.sender[:64]} on a key of {keys.sender_of(event.key)}")
            return None
        return msg

    def _count_sender(self, sender: str, kind: str) -> None:
        slot = (sender, kind) if (sender, kind) in self.bad or len(self.bad) < MAX_BAD_SENDERS else ("*", "*")
        self.bad[slot] += 1

    def _count_bad(self, key: str, payload: bytes, why: object, now: float) -> None:
        """One bad message: counted per key expression (logged with limits), and per claimed sender."""
        kind, sender = kind_of(payload)
        self._count_sender(sender, kind)
        self.bad_in.record(key, kind, sender, why, now)

    @property
    def recovering(self) -> bool:
        if self.recovering_until is None:
            return False
        if self.clock() < self.recovering_until:
            return True
        self.recovering_until = None
        log.warning("recovered: taking new work again (%d contracts held after reconciling)", len(self.bidder.held))
        return False

    def _namesake(self, msg: Capabilities) -> None:
        """Another process announces as this robot.  The one that started later leaves:
        sequence numbers start at the wall clock of the start (protocol/replay.py)."""
        if msg.seq and msg.seq < self._seq_start:
            self.duplicate_of = msg.msg_id[:64]
            log.error("DUPLICATE: an agent that started earlier speaks as robot %s (its message %s): "
                      "this one stops", self.me.id, msg.msg_id[:64])
        elif self.faults["namesake"] == 0:
            self.faults["namesake"] += 1
            log.error("DUPLICATE: a second agent speaks as robot %s (message %s); it started later and "
                      "must stop", self.me.id, msg.msg_id[:64])

    def _check_isolation(self, now: float) -> None:
        others = [r.id for r in self.fleet.robots if r.id != self.me.id]
        if others and self._opened_at is not None and now - self._opened_at >= ISOLATION_WARN_S:
            self.isolated = True
            log.error("ISOLATED: reaches none of the %d peers its fleet file lists (%s) after %.0f s: check their "
                      "endpoints, that each certificate's subjectAltName is the address dialled, the CA and the "
                      "ACL; not tendering orders alone until a peer is seen", len(others),
                      ", ".join(others[:8]) + (" ..." if len(others) > 8 else ""), now - self._opened_at)

    def _heard_from(self, robot: str, msg_id: str, now: float) -> None:
        """An announcement from ``robot``: if it is believed gone and keeps announcing, this
        robot's view of who is live is stale; it rebuilds it as after a pause."""
        if robot in self.live and robot != self.me.id:  # its own silence is no dead link (it is not probed)
            self._announced[robot] = now
        if robot in self.live or robot == self.me.id or robot not in self._fleet_ids:
            return
        # one life of it (its message ids begin with its boot): the last words of a life that
        # ended, then a restarted one announcing before its token arrives, prove nothing
        life = f"{robot}/{msg_id.rpartition('.')[0]}"
        first = self._heard_unlive.setdefault(life, now)
        if now - first < BLIND_S or now - self._blind_reopen_at < BLIND_REOPEN_EVERY_S or self._resync is not None:
            return
        self._heard_unlive.clear()
        self._blind_reopen_at = now
        log.warning("BLIND: %s has announced itself for %.1f s but its liveliness token is not seen here: this "
                    "robot's view of the fleet is stale", robot, now - first)
        self._resumed(now, paused=False)

    def _check_mute(self, now: float) -> None:
        """Probe each live peer silent for MUTE_ANNOUNCES announcement periods (see there)."""
        if self._resync is not None:
            return
        quiet_s = MUTE_ANNOUNCES * self.fleet.timing.announce_s
        for robot, at in sorted(self._announced.items()):
            if now - at >= quiet_s and robot in self.live and not self._querying("probe", robot):
                self._announced[robot] = now  # one probe per silence
                self._guard("probe", self._start_query, "probe", robot, now)

    def _probed(self, robot: str, answered: bool, now: float) -> None:
        if answered or robot not in self.live or self._resync is not None \
                or now - self._blind_reopen_at < BLIND_REOPEN_EVERY_S:
            return
        self._blind_reopen_at = now
        log.warning("MUTE: %s is live by its token here but has not announced itself for %.0f s and does not answer: "
                    "the link to it is dead although this session keeps its token", robot,
                    MUTE_ANNOUNCES * self.fleet.timing.announce_s)
        self._resumed(now, paused=False)

    def _resumed(self, now: float, paused: bool = True) -> None:
        """This process did not run for longer than its lease (the bus's pause watch says so).

        Its peers have closed its links meanwhile and may have given its jobs to others (or
        taken its orders over); its own session may keep a view in which every peer is gone
        for good (Bus.reopen).  So: a new session, no new work for RECOVER_S (the tenderers'
        states and audits take back what was re-awarded; its stale holdings are never the
        reason a job is held twice for long), and no take-over until the live set is rebuilt.
        """
        assert self.bus is not None
        self._pauses = getattr(self.bus, "pauses", 0)
        lease_s = self.fleet.zenoh.lease_ms / 1000
        why = f"this process did not run for {getattr(self.bus, 'last_pause_s', 0.0):.1f} s (lease {lease_s:.1f} s): " \
              "its links lapsed" if paused else "its liveliness view is stale"
        log.warning("RESUMED: %s; opening its session again, re-checking who is live, taking no new work for %.0f s "
                    "(%d contracts held)", why, RECOVER_S, len(self.bidder.held))
        reopen = getattr(self.bus, "reopen", None)
        if reopen is not None:
            try:
                reopen()
            except TendernetError as exc:  # no session: nothing this robot says reaches anyone
                self.broken = f"robot {self.me.id}: its Zenoh session could not be opened again ({exc})"
                log.error("%s: stopping", self.broken)
                return
        self._resync = (now + max(RESYNC_S, lease_s), {self.me.id})
        self._announced = dict.fromkeys(self._announced, now)  # silence is counted from the new session
        self.recovering_until = max(self.recovering_until or now, now + RECOVER_S)
        self._next_announce = 0.0

    def _resynced(self, now: float) -> None:
        """The new session had its time: whoever was not seen again is gone; orders whose
        tenderer is not live are elected again over the rebuilt live set."""
        assert self._resync is not None
        seen = self._resync[1]
        self._resync = None
        for robot in sorted(self.live - seen):
            self._membership(robot, False, now)
        log.info("live again after the pause: %s", ", ".join(sorted(self.live)))
        for order_id in sorted(self.orders):
            claimed = self.claimed_by.get(order_id)
            if order_id not in self.tenders and (claimed not in self.live or claimed == self.me.id):
                self._maybe_take_over(order_id, now)

    def _membership(self, robot: str, alive: bool, now: float) -> None:
        if alive and self._resync is not None:
            self._resync[1].add(robot)
        if alive:
            for life in [k for k in self._heard_unlive if k.partition("/")[0] == robot]:
                del self._heard_unlive[life]
        if alive:
            if robot not in self.live:
                self.replays.restarted(robot)  # a new life may be numbered below the old one
                self.live.add(robot)
                if robot != self.me.id:
                    log.info("robot %s is live", robot)  # (its leaving is logged too: a flapping view shows)
                self._next_announce = 0.0  # let the newcomer learn our capabilities (and feeders what we see)
                for tender in self.tenders.values():  # and the truth about our orders: a
                    tender.changed_at = now  # restarted robot drops what is no longer its own
            if robot != self.me.id and not self.met_peer:
                self.met_peer = True
                if self.isolated:
                    self.isolated = False
                    log.warning("no longer isolated: %s reached; tendering the orders held back", robot)
                for order_id in sorted(o for o in self.orders if o not in self.claimed_by):
                    self._elect(self.orders[order_id])  # orders held back while alone
            return
        if robot == self.me.id or robot not in self.live:
            return
        self.live.discard(robot)
        self._announced.pop(robot, None)
        self._next_announce = 0.0  # what we see changed: say so at once
        log.info("robot %s left", robot)
        for tender in self.tenders.values():
            tender.on_robot_lost(robot, now)
        for order_id, owner in list(self.claimed_by.items()):
            if owner == robot:
                self._maybe_take_over(order_id, now)

    # --- contract queries (never blocking the loop) ---------------------------------------

    def _querying(self, purpose: Purpose, order_id: str) -> bool:
        return any(q.purpose == purpose and q.order_id == order_id for q in self._queries.values())

    def _start_query(self, purpose: Purpose, order_id: str, now: float) -> None:
        """Ask every robot for its contract list; :meth:`_finish_query` continues when they answered.

        A ``probe`` asks one robot only (``order_id`` names it)."""
        assert self.bus is not None
        self._query_n += 1
        tag = f"{purpose}/{order_id}/{self._query_n}"
        # recorded first: if the query cannot even be sent, its deadline still ends it
        self._queries[tag] = _PendingQuery(purpose, order_id, now + QUERY_TIMEOUT_S + QUERY_GRACE_S)
        f = self.fleet.name
        selector = keys.contracts(f, order_id) if purpose == "probe" else keys.contracts_all(f)
        self.bus.query_async(selector, tag, QUERY_TIMEOUT_S)

    def _on_reply(self, event: BusEvent, now: float) -> None:
        q = self._queries.get(event.tag)
        if q is None:
            return  # late: that query already ended
        if event.kind == "reply_done":
            del self._queries[event.tag]
            self._guard(f"query.{q.purpose}", self._finish_query, q, now)
            return
        msg = self._decode_keyed(event, now)
        if msg is None:
            return
        if isinstance(msg, Contracts) and msg.robot == msg.sender and msg.robot in self.live \
                and msg.robot != self.me.id:
            q.replies[msg.robot] = msg

    def _finish_query(self, q: _PendingQuery, now: float) -> None:
        lists = dict(q.replies)
        lists[self.me.id] = self.bidder.contracts()  # our own list, as it is now
        if q.purpose == "probe":
            self._probed(q.order_id, q.order_id in q.replies, now)
        elif q.purpose == "improve":
            self._improve(q.order_id, lists, now)
        elif q.purpose == "audit":
            self._audit(lists, now)
        else:
            self._take_over(q.order_id, lists, now)

    def _maybe_take_over(self, order_id: str, now: float) -> None:
        order = self.orders.get(order_id)
        if order is None or self._resync is not None:
            return  # (after a pause, the live set is rebuilt first: see _resynced)
        new = tenderer_of(order_id, self.live)
        self.claimed_by[order_id] = new or ""
        if new != self.me.id or order_id in self.tenders or self._querying("take_over", order_id):
            return
        self._successions.add(order_id)
        self._start_query("take_over", order_id, now)

    def _take_over(self, order_id: str, lists: dict[str, Contracts], now: float) -> None:
        order = self.orders.get(order_id)
        if order is None or self.claimed_by.get(order_id) != self.me.id or order_id in self.tenders \
                or self._resync is not None:
            return  # membership changed again while the lists were on their way (or is being rebuilt)
        elected = tenderer_of(order_id, self.live)
        if elected is not None and elected != self.me.id:
            # the robot whose loss started this came back meanwhile (a peer that resumed from a
            # freeze sees everyone leave and return within a moment): it tenders, not this one
            self.claimed_by[order_id] = elected or ""
            self._successions.discard(order_id)
            log.info("not taking over order %s: %s is live again", order_id, elected)
            return
        held: dict[str, str] = {}
        done: set[str] = set()
        for robot, msg in sorted(lists.items()):
            for h in msg.contracts:
                if h.order_id == order_id:
                    held.setdefault(h.job.job_id, robot)
                    if h.done:
                        done.add(h.job.job_id)
        how = "taking over" if order_id in self._successions else "tendering"
        self._successions.discard(order_id)
        log.info("%s order %s (%d jobs, %d held by live robots, %d done)", how, order_id, len(order.jobs),
                 sum(1 for j in order.jobs if j.job_id in held), len(done))
        # above every tenderer of it this robot heard of; a succession is above its predecessor
        # even if none of its states arrived here
        known = self.claims.get(order_id)
        epoch = (known.epoch if known is not None else 0 if how == "taking over" else -1) + 1
        self.claims[order_id] = Claim(epoch, self.me.id)
        tender = OrderTender.take_over(order, self.me.id, held, self.next_id, timing=self.timing,
                                       credit_params=self.credit_params, epoch=epoch,
                                       objective=self.fleet.objective)
        tender.completed |= done & set(tender.assigned)  # a done job is neither re-tendered nor re-credited
        tender.changed_at = now  # say so at once: its state (and epoch) is what fences a former tenderer
        self.tenders[order_id] = tender
        self._journal_orders()
        if self.improver is not None and not tender.improved:
            self._guard("improve.warm", self.improver.warm)  # its start-up overlaps the auction

    def _resubmit_orders(self) -> None:
        """Orders journaled by this robot as their tenderer, submitted again after a restart.

        A restarted tenderer does not resume from its memory of the order (it may be stale:
        the fleet may have moved on without it); it submits the order as a feeder would, the
        present fleet elects a tenderer, and that tenderer starts from what the robots hold
        (every tender does, see _elect) and re-tenders the rest: jobs a robot lost with its
        journal included, which nobody else could know of after a restart of the whole fleet.
        """
        assert self.bus is not None
        self._resubmit_tries += 1
        for order_id, order in list(self._resubmit.items()):
            if order_id in self._stated or order_id in self.tenders or self._resubmit_tries > RESUBMIT_TRIES:
                del self._resubmit[order_id]
                continue
            again = msgspec.structs.replace(order, sender=self.me.id, msg_id=self.next_id())
            self.bus.put(keys.order(self.fleet.name, self.me.id, order_id), encode(self.sequencer.stamp(again)))
        if self._resubmit_tries == 1 and self._resubmit:
            log.info("submitting again the %d orders this robot tendered before it restarted", len(self._resubmit))

    def _journal_orders(self) -> None:
        self.journal.save_orders({o: t.order for o, t in self.tenders.items()})

    def _audit(self, lists: dict[str, Contracts], now: float) -> None:
        """Every open order this robot tenders, checked against the robots' lists (reconcile)."""
        for order_id, tender in list(self.tenders.items()):
            if not tender.open_jobs():
                continue
            before = tender.repairs
            self._send(tender.reconcile(lists, now))
            if tender.suspects:
                kinds = Counter(kind for kind, *_ in tender.suspects)
                log.info("order %s: the audit (%d lists) finds %s; repaired if the next audit agrees", order_id,
                         len(lists), ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())))
            if tender.repairs != before:
                log.warning("order %s: the audit repaired %d discrepancies between its state and what the "
                            "robots hold (%d in all)", order_id, tender.repairs - before, tender.repairs)

    def _improve(self, order_id: str, lists: dict[str, Contracts], now: float) -> None:
        """The improvement step for an allocated order: transfers between robots (roles/improve.py)."""
        tender = self.tenders.get(order_id)
        if tender is None or not tender.wants_improvement():
            return  # the order changed while the lists were on their way; the next step asks again
        live_caps = {r: c for r, c in self.caps.items() if r in self.live}
        if set(lists) < set(live_caps):  # somebody did not answer: leave the plan as it is
            tender.start_transfers([], now)
            return
        search = transfer_search(order_id, live_caps, lists, self.fleet.metric, cost_fn=self.cost_fn,
                                 objective=tender.objective)
        if search is None:
            tender.start_transfers([], now)
            return
        assert self.improver is not None
        budget = min(IMPROVE_BUDGET_MAX_S, IMPROVE_BUDGET_S + IMPROVE_BUDGET_PER_JOB_S * len(search.job_ids))
        self._improving[order_id] = (search, dict(tender.assigned), now)
        self.improver.submit(order_id, search, int(self.bidder.rng.integers(2**62)), budget)

    def _improved(self, order_id: str, routes: list[list[int]] | None, now: float) -> None:
        """The search came back (or failed): its transfers, if the order is still as it was searched."""
        entry = self._improving.pop(order_id, None)
        assert self.improver is not None
        for why in self.improver.failures:
            self.faults["improve.worker"] += 1
            log.warning("order %s: the improvement search failed (%s); the plan stays as it is", order_id, why)
        self.improver.failures.clear()
        if entry is None:
            return  # forgotten meanwhile
        search, assigned, t0 = entry
        tender = self.tenders.get(order_id)
        if tender is None or not tender.wants_improvement():
            return  # stepped down, or the order changed meanwhile (it asks again once allocated)
        if tender.assigned != assigned:
            return  # allocated again after a change: the search was on an old plan; the next step asks again
        transfers: list[tuple[str, str, str]] = []
        planned: dict[str, list[str]] | None = None
        if routes is not None and improves_on(search, routes):
            # the planned lists also when no job moves: an order within the lists may be the gain
            transfers, planned = transfers_of(search, routes), planned_lists(search, routes)
        if routes is not None:
            log.info("order %s: improvement step proposes %d transfers (%.2f s, off the loop): %s %.3f -> %.3f",
                     order_id, len(transfers), now - t0, search.objective, search_key(search, search.current)[0],
                     search_key(search, routes)[0])
        tender.start_transfers(transfers, now, planned)

    # --- retention ------------------------------------------------------------------------

    def _prune(self, now: float) -> None:
        """Forget finished orders (see :data:`FINISHED_RETENTION_S` and :data:`ORDER_RETENTION_S`)."""
        open_orders = {h.order_id for h in self.bidder.held}
        for order_id in list(self.orders):
            tender = self.tenders.get(order_id)
            if tender is not None:
                finished = tender.settled() and set(tender.assigned) <= tender.completed \
                    and not self._querying("improve", order_id) and order_id not in self._improving
                if not finished:
                    self._finished_since.pop(order_id, None)
                elif now - self._finished_since.setdefault(order_id, now) >= FINISHED_RETENTION_S:
                    self._forget(order_id)
            elif order_id not in open_orders and not self._querying("take_over", order_id) and (
                    now - self._heard.get(order_id, now) >= ORDER_RETENTION_S
                    or now - self._finished_since.get(order_id, now) >= FINISHED_RETENTION_S):
                self._forget(order_id)

    def _forget(self, order_id: str) -> None:
        log.info("forgetting finished order %s", order_id)
        tendered = order_id in self.tenders
        for table in (self.tenders, self.orders, self.claimed_by, self._heard, self._finished_since, self.claims,
                      self._full_pool_to, self._order_jobs):
            table.pop(order_id, None)  # type: ignore[attr-defined]
        self._said_settled.discard(order_id)
        self._stated.discard(order_id)
        self._successions.discard(order_id)
        for key in [k for k in self._award_seq if k[0] == order_id]:
            del self._award_seq[key]
        if not self.bidder.holds_any(order_id):
            self.bidder.forget_order(order_id)
        if tendered:
            self._journal_orders()
        self._forgotten[order_id] = None
        while len(self._forgotten) > MAX_FORGOTTEN:
            del self._forgotten[next(iter(self._forgotten))]

    # --- authority: who may say what ---------------------------------------------------------

    def _rightful(self, order_id: str) -> str:
        """The tenderer this peer believes in for ``order_id``.

        The one it recorded when the order arrived (updated on take-over); for an order it
        has not seen, the election over its live set *without itself*: a robot that does
        not tender an order cannot be its tenderer, and a robot restarted from its journal
        (which forgot its claims) must believe the peer that took its order over.
        """
        claimed = self.claimed_by.get(order_id)
        if claimed is not None:
            return claimed
        if order_id in self.tenders:
            return self.me.id
        return tenderer_of(order_id, self.live - {self.me.id}) or ""

    def _outranks(self, state: OrderState) -> bool:
        """Whether ``state``'s sender may state the order: its claim (epoch, sender) wins over
        the best claim this robot heard, or over its own tender (:func:`outranks`).

        The rule every peer applies alike, to what tenderers said rather than to whom its own
        view elects: two tenderers of one order (a frozen one that came back, both sides of a
        healed partition) end with one, the same for all, even when a link that flapped left
        some peer electing a third robot that never tendered it (issue 8, partition-tenderer
        seed 3001).  Where no claim was heard yet, any stated one is better than a guess.
        """
        order_id = state.order_id
        own = self.tenders.get(order_id)
        known = Claim(own.epoch, self.me.id) if own is not None else self.claims.get(order_id)
        return outranks(order_id, Claim(state.epoch, state.sender), known)

    def _succeeded_by(self, state: OrderState) -> None:
        """Another robot tenders this order with a better claim: believe it; step down if this one tendered."""
        order_id = state.order_id
        previous = self._rightful(order_id)
        self.claimed_by[order_id] = state.sender
        if order_id in self.tenders:
            del self.tenders[order_id]
            self._journal_orders()
            log.warning("order %s is tendered by %s (epoch %d) as well as by this robot: stepping down "
                        "(its audit reconciles what both allocated)", order_id, state.sender, state.epoch)
        else:
            log.info("order %s: now tendered by %s (epoch %d), not %s", order_id, state.sender, state.epoch,
                     previous or "(unknown)")

    def _my_tenderers(self) -> set[str]:
        """Who may update this robot's credit: whoever awarded one of its contracts, and the
        present tenderer of each of their orders (a take-over does not rewrite the contract)."""
        contracts = (*self.bidder.held, *self.bidder.completed)
        return {h.tenderer for h in contracts} | {self._rightful(o) for o in {h.order_id for h in contracts}}

    def _refusal(self, msg: Msg) -> str | None:
        """Why ``msg`` is beyond its sender's authority (None: it may say this).

        Issue 9's receiver-side rules: a robot speaks only for itself (announcements,
        bids, confirmations, progress, results); calls for bids, cancels, order states and
        awarded notices come only from the order's elected tenderer (awards are declined by
        the bidder itself, so the tenderer hears why); credit updates only from a tenderer
        this robot has a contract with, and within the credit's bounds (7).  Bids are not
        bounded below: (14)'s extra-cost term is negative when the GA re-orders the list
        better than it stood, so a negative bid is legitimate.  Senders are
        named in the payload until keys name them (issue 9, item 2); then these checks
        bind to authenticated identities unchanged.
        """
        match msg:
            case Capabilities() if msg.sender != msg.robot:
                return "announces for another robot"
            case Bid() | NoBid() | Confirm() | Decline() | Progress() | Result() if msg.sender != msg.robot:
                return "speaks for another robot"
            case CallForBids() if not (msg.sender == msg.tenderer == self._rightful(msg.order_id)):
                return "calls for bids without being the order's tenderer"
            case CallForBids() if msg.order_id in self.orders and not self._in_order(msg.order_id, msg):
                return "calls for bids on jobs that are not in the order"
            case OrderState() if msg.sender != msg.tenderer or not self._outranks(msg):
                return "states an order it does not tender"
            case Cancel() if msg.sender != self._rightful(msg.order_id) and not any(
                    h.tenderer == msg.sender for h in self.bidder.held
                    if h.order_id == msg.order_id and h.job.job_id == msg.job_id):
                return "cancels a contract it did not award"
            case Awarded() if msg.sender != self._rightful(msg.order_id):
                return "announces an award for an order it does not tender"
            case Result() | Progress() if msg.order_id in self.tenders and \
                    not self.tenders[msg.order_id].may_report(msg.robot, msg.job_id):
                return "reports on a job it does not hold"
            case CreditUpdate() if msg.robot == self.me.id and msg.sender not in self._my_tenderers():
                return "updates credit without a contract with this robot"
            case CreditUpdate() if msg.credit > self.credit_params.beta:
                return "credit above its upper limit beta (7)"
        return None

    def _refuse(self, msg: Msg, why: str) -> None:
        # keyed and rate-limited by the key it came on, never by the sender it claims (forgeable)
        self.refusals.record(self._event_key, type(msg).__name__, msg.sender, why, self.clock())

    def _dispatch(self, msg: Msg, now: float) -> None:
        why = self._refusal(msg)
        if why is not None:
            self._refuse(msg, why)
            return
        order_id = getattr(msg, "order_id", None)
        if order_id is not None and order_id in self.orders:
            self._heard[order_id] = now
        if isinstance(msg, CallForBids) and msg.pool_ids:
            resolved = self._resolved_pool(msg)
            if resolved is None:  # named jobs of an order it does not hold: ask for them in full
                self._send([Send("reply", msg.order_id, NoBid(
                    sender=self.me.id, msg_id=self.next_id(), order_id=msg.order_id, round=msg.round,
                    robot=self.me.id, needs_jobs=True, reason="the call named jobs of an order it does not hold"))])
                return
            msg = resolved
        match msg:
            case Capabilities() if msg.robot == self.me.id and not msg.msg_id.startswith(self._id_prefix):
                self._namesake(msg)
            case Capabilities():
                self.caps[msg.robot] = msg
                self._heard_from(msg.robot, msg.msg_id, now)
            case Order():
                self._on_order(msg, now)
            case CallForBids() if self.recovering:
                self._send([Send("reply", msg.order_id, NoBid(
                    sender=self.me.id, msg_id=self.next_id(), order_id=msg.order_id, round=msg.round,
                    robot=self.me.id, reason="recovering: its journal was lost, reconciling first"))])
            case Award() if self.recovering and not self.bidder.holds(msg.order_id, msg.job.job_id):
                self._send([Send("reply", msg.order_id, self.bidder._decline(msg, "recovering its journal"))])
            case CallForBids():  # from the rightful tenderer (checked above; rate-limited in _cfp_welcome)
                # priced within what is left of its budget since this batch began (it may have
                # waited behind other work of the loop)
                self._send([Send("reply", msg.order_id, self.bidder.on_cfp(msg, self._batch_at))])
            case Award():
                reply = self.bidder.on_award(msg, tenderer_ok=msg.sender == self._rightful(msg.order_id), now=now)
                self._send([Send("reply", msg.order_id, reply)])
                if isinstance(reply, Confirm):
                    self._award_seq[(msg.order_id, msg.job.job_id)] = (msg.sender, msg.seq)
                    # the next call for bids will most likely be this pool less this job: price it
                    # now, while the confirmation travels and the tenderer opens the round
                    self.bidder.prefetch(msg.order_id)
            case Cancel():
                if msg.robot == self.me.id:
                    self.bidder.on_cancel(msg)
            case OrderState():
                if msg.order_id in self.orders or self.bidder.holds_any(msg.order_id):
                    # (only orders this robot knows: a stream of states for invented orders grows nothing)
                    if msg.sender != self._rightful(msg.order_id):
                        self._succeeded_by(msg)
                    self.claims[msg.order_id] = Claim(msg.epoch, msg.sender)
                    if msg.done and msg.sender == self._rightful(msg.order_id) and msg.order_id not in self.tenders:
                        self._finished_since.setdefault(msg.order_id, now)
                if msg.order_id in self._resubmit:
                    self._stated.add(msg.order_id)
                self.bidder.on_state(self._fenced(msg))
            case NoBid() if msg.needs_jobs:
                tender = self.tenders.get(msg.order_id)
                if tender is not None and msg.robot in self._fleet_ids:
                    # it lacks the order: from now on its calls carry the pool in full, this one too
                    self._full_pool_to.setdefault(msg.order_id, set()).add(msg.robot)
                    if tender.cfp is not None and tender.phase == "collecting" and msg.round == tender.round:
                        self._send([Send("inbox", msg.robot, tender.cfp)])
            case Bid() | NoBid():
                tender = self.tenders.get(msg.order_id)
                if tender is not None:
                    tender.on_answer(msg)
            case Confirm():
                tender = self.tenders.get(msg.order_id)
                if tender is not None:
                    self._send(tender.on_confirm(msg, now))
            case Decline():
                tender = self.tenders.get(msg.order_id)
                if tender is not None:
                    tender.on_decline(msg, now)
            case Awarded():
                self.bidder.on_awarded(msg)
            case Result():
                tender = self.tenders.get(msg.order_id)
                if tender is not None:
                    self._send(tender.on_result(msg, now))
            case Progress():
                tender = self.tenders.get(msg.order_id)
                if tender is not None:
                    tender.on_progress(msg)
            case CreditUpdate():
                if msg.robot == self.me.id:
                    self.bidder.credit[msg.kind] = msg.credit
            case _:
                pass

    def _fenced(self, state: OrderState) -> OrderState:
        """``state`` with the jobs this robot confirmed after the state was stamped counted as
        pending to it (the bidder then keeps them: the state is older than their award)."""
        newer = {job: self.me.id for (order, job), (sender, seq) in self._award_seq.items()
                 if order == state.order_id and sender == state.sender and seq > state.seq}
        held = {(h.order_id, h.job.job_id) for h in self.bidder.held}
        for k in [k for k in self._award_seq if k not in held]:
            del self._award_seq[k]  # bounded by the list: only held jobs need the fence
        if not newer:
            return state
        return msgspec.structs.replace(state, pending={**state.pending, **newer})

    def _cfp_welcome(self, sender: str, event: BusEvent, now: float) -> bool:
        """False for a call for bids on an order nobody submitted, beyond ``sender``'s limit.

        Checked on the peeked (type, order_id), before the pool is decoded: a storm of
        such calls costs a skim per message.  Dropped without an answer (answering would
        double what a storm costs); a tenderer whose Order was really lost re-asks silent
        bidders, and the feeder repeats the Order.
        """
        kind, order_id = peek_order(event.payload)
        if kind != "cfp" or order_id in self.orders or self.unknown_cfp_limit.allow(sender, now):
            return True
        self.refusals.record(event.key, "CallForBids", sender,
                             "calls for bids on orders nobody submitted, faster than the limit", now)
        return False

    def _in_order(self, order_id: str, cfp: CallForBids) -> bool:
        """Whether every job ``cfp`` calls for, in full or by name, is one of the order's."""
        known = self._jobs_of(order_id) or {}
        return all(j.job_id in known for j in cfp.pool) and all(i in known for i in cfp.pool_ids)

    def _on_order(self, order: Order, now: float) -> None:
        if order.order_id in self.orders or order.order_id in self._forgotten:
            return  # duplicate (the feeder repeats until the order is taken), or finished and forgotten
        if not self.order_limit.allow(order.sender, now):
            # not remembered: the feeder repeats an order until it is taken, so a real one
            # held back here is taken later; every peer applies the same limit to the same sender
            self._refuse(order, "submits new orders faster than the limit")
            return
        self.orders[order.order_id] = order
        self._heard[order.order_id] = now
        if not self.met_peer and any(r.id != self.me.id for r in self.fleet.robots):
            # alone since start although the fleet file lists peers: a misconfiguration or a
            # cut, not a fleet of one; tendering now would be split brain (see _check_isolation)
            log.info("order %s held back: no peer reached yet", order.order_id)
            return
        self._elect(order)

    def _elect(self, order: Order) -> None:
        if self._resync is not None:
            return  # elected over the rebuilt live set (see _resynced)
        tenderer = tenderer_of(order.order_id, self.live)
        self.claimed_by[order.order_id] = tenderer or ""
        if tenderer == self.me.id and not self._querying("take_over", order.order_id):
            # Even a new order starts from what the robots already hold of it: an order
            # re-submitted after a fleet restart (journaled by its tenderer, see open()) or
            # after a partition must not be tendered twice.  One query, milliseconds on loopback.
            self._start_query("take_over", order.order_id, self.clock())

    def run(self, stop: object | None = None, max_s: float | None = None) -> None:
        """Run until ``stop.is_set()`` (a threading/multiprocessing Event) or ``max_s``."""
        t0 = self.clock()
        self.open()
        try:
            while not (stop is not None and stop.is_set()):  # type: ignore[attr-defined]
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
