"""One robot's agent process: a bidder always, the tenderer of the orders it is elected for.

A single thread runs everything: Zenoh callbacks enqueue events, :meth:`Agent.step`
takes them off, hands them to the pure roles and sends what the roles return.  Nothing
that arrives can raise into this loop: an undecodable or invalid message is counted and
logged once per sender and kind.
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

import numpy as np
from tendernet.agent.costs import travel_costs
from tendernet.agent.drivers.base import Driver
from tendernet.agent.planning.ga import GAParams
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.election import tenderer_of
from tendernet.agent.roles.executor import Executor
from tendernet.agent.roles.improve import plan_transfers
from tendernet.agent.roles.send import Send
from tendernet.agent.roles.tenderer import OrderTender, Timing
from tendernet.agent.runtime.journal import Journal
from tendernet.protocol import keys
from tendernet.protocol.bus import Bus, BusEvent, peer_config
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
    WireError,
    decode,
    encode,
    kind_of,
)

log = logging.getLogger("tendernet.agent")


def query_contracts(bus: Bus, fleet: str, live: set[str]) -> dict[str, Contracts]:
    """robot -> its contract list, from the contracts queryables of the live robots."""
    out: dict[str, Contracts] = {}
    for raw in bus.query(keys.contracts_all(fleet), timeout_s=1.0):
        try:
            msg = decode(raw)
        except WireError:
            continue
        if isinstance(msg, Contracts) and msg.robot in live:
            out[msg.robot] = msg
    return out


@dataclass
class Agent:
    STATE_EVERY_S = 1.0  # how often a tenderer repeats its orders' state

    fleet: FleetConfig
    robot_id: str
    journal_path: Path | None = None
    drop: float = 0.0
    seed: int = 0
    extra_connect: list[str] = field(default_factory=list)
    clock: Callable[[], float] = time.monotonic  # the loop's only source of time (tests pass a fake)

    def __post_init__(self) -> None:
        me = self.fleet.robot(self.robot_id)
        self.me = me
        boot = f"{int(time.time() * 1000) % 10**9:09d}"
        counter = itertools.count()
        self.next_id = lambda: f"{me.id}.{boot}.{next(counter)}"
        self.journal = Journal(self.journal_path, me.id)
        self.bidder = Bidder(RobotSpec(me.id, tuple(me.start), me.speed, dict(me.capabilities)), self.fleet.metric,
                             np.random.default_rng(self.seed), GAParams(), next_id=self.next_id,
                             credit_initial=self.fleet.credit.initial, credit_beta=self.fleet.credit.beta,
                             on_change=self.journal.save)
        self.bidder.held = self.journal.load()
        self.cost_fn = None
        if self.fleet.twin.listen is not None and self.fleet.twin.price_by_layout:
            # price what the twin will drive: paths around shelves (one cached roadmap per layout, radius)
            self.cost_fn = travel_costs(self.fleet.metric, self.fleet.twin.layout, me.radius)
            self.bidder.cost_fn = self.cost_fn
        self.bidder.pricing_budget_s = self.fleet.timing.bid_deadline_s / 2  # a bid must beat the round's deadline
        t = self.fleet.timing
        self.timing = Timing(bid_deadline_s=t.bid_deadline_s, confirm_deadline_s=t.confirm_deadline_s,
                             award_retries=t.award_retries)
        self.live: set[str] = set()
        self.caps: dict[str, Capabilities] = {}
        self.orders: dict[str, Order] = {}
        self.claimed_by: dict[str, str] = {}  # order -> the tenderer this peer believes in
        self.awarded_seen: dict[str, set[str]] = {}
        self.tenders: dict[str, OrderTender] = {}
        self.bad: Counter[tuple[str, str]] = Counter()
        self._contracts_bytes = encode(self.bidder.contracts())
        self._next_announce = 0.0
        self._next_state = 0.0
        self._snapshot: tuple = ()
        self.executor: Executor | None = None
        self.bus: Bus | None = None

    # --- wiring -----------------------------------------------------------------------

    def open(self, bus: Bus | None = None, driver: Driver | None = None) -> Bus:
        """Join the fleet: on ``bus`` if given (a test's fake), else a new Zenoh session; execute
        through ``driver`` if given, else the twin's when the fleet has one."""
        others = [r.listen for r in self.fleet.robots if r.id != self.me.id]
        if self.fleet.twin.listen is not None:
            others.append(self.fleet.twin.listen)
        if bus is None:
            cfg = peer_config([self.me.listen], others + self.fleet.zenoh.connect + self.extra_connect,
                              self.fleet.zenoh.lease_ms, self.fleet.zenoh.config_file)
            bus = Bus(cfg, drop=self.drop, seed=self.seed).__enter__()
        tr = self.bus = bus
        f, me = self.fleet.name, self.me.id
        for key in (keys.inbox(f, me), keys.order_all(f), keys.news_all(f), keys.caps_all(f), keys.reply_all(f)):
            tr.subscribe(key)
        tr.serve(keys.contracts(f, me), lambda: self._contracts_bytes)
        tr.declare_token(keys.alive(f, me))
        tr.watch_liveliness(keys.alive_all(f))
        if driver is None and self.fleet.twin.listen is not None:  # execute the list in the twin
            from tendernet.agent.drivers.twin import TwinDriver

            driver = TwinDriver(tr, f, me)
        if driver is not None:
            self.executor = Executor(self.bidder, driver, self.next_id,
                                     wake=lambda: tr.events.put_nowait(BusEvent("wake", "")))
        self.live.add(me)
        self.caps[me] = self._my_caps()
        log.info("agent %s up in fleet %s: listening on %s, %d peers configured, %d contracts from the journal",
                 me, f, self.me.listen, len(others), len(self.bidder.held))
        return tr

    def close(self) -> None:
        if self.bus is not None:
            self.report()
            self.bus.close()
            self.bus = None

    def report(self) -> None:
        """One summary line per tendered order and one for the transport (read by the benchmarks)."""
        for order_id, t in self.tenders.items():
            lat = np.array(t.latencies) if t.latencies else np.zeros(1)
            log.info("STATS order=%s awards=%d rounds=%d messages=%d latency_p50=%.4f latency_p99=%.4f",
                     order_id, t.awards, t.round, t.messages_out, np.percentile(lat, 50), np.percentile(lat, 99))
        if self.bus is not None:
            bad = sum(self.bad.values())
            log.info("STATS transport sent=%d dropped=%d bad_in=%d", self.bus.sent, self.bus.dropped, bad)

    def _my_caps(self) -> Capabilities:
        # position: where this robot's open list starts (it moves as contracts complete)
        return Capabilities(sender=self.me.id, msg_id=self.next_id(), robot=self.me.id,
                            capabilities=dict(self.me.capabilities), speed=self.me.speed,
                            position=tuple(self.bidder.robot.start))

    def _send(self, out: list[Send]) -> None:
        assert self.bus is not None
        f = self.fleet.name
        for item in out:
            key = {"inbox": keys.inbox, "news": keys.news, "reply": keys.reply}[item.dest](f, item.target)
            self.bus.put(key, encode(item.msg))

    # --- the loop -----------------------------------------------------------------------

    def step(self, timeout: float = 0.02) -> None:
        """Handle what arrived (up to a bounded batch), then advance every timer."""
        assert self.bus is not None
        now = self.clock()
        if now >= self._next_announce:
            self.bus.put(keys.caps(self.fleet.name, self.me.id), encode(self._my_caps()))
            self._next_announce = now + self.fleet.timing.announce_s
        try:
            event = self.bus.events.get(timeout=timeout)
        except queue.Empty:
            event = None
        handled = 0
        while event is not None and handled < 500:
            self._on_event(event, self.clock())
            handled += 1
            try:
                event = self.bus.events.get_nowait()
            except queue.Empty:
                event = None
        now = self.clock()
        if self.executor is not None:
            before = self.bidder.version
            self._send(self.executor.tick(now))
            if self.bidder.version != before:
                self.caps[self.me.id] = self._my_caps()
                self._next_announce = 0.0  # the tenderers should price from where we are now
        live_caps = {r: c for r, c in self.caps.items() if r in self.live}
        publish_state = now >= self._next_state
        if publish_state:
            self._next_state = now + self.STATE_EVERY_S
        for order_id, tender in self.tenders.items():
            self._send(tender.tick(now, live_caps, self.caps))
            if tender.wants_improvement():
                self._improve(order_id, tender, live_caps, now)
            if publish_state and tender.state_worth_repeating(now):
                self._send([Send("news", order_id, tender.state())])
        snapshot = (self.bidder.version, len(self.tenders), tuple(sorted(self.bidder.credit.items())),
                    self.bidder.executing)
        if snapshot != self._snapshot:  # re-encode the queryable's answer only when it changed
            self._snapshot = snapshot
            self._contracts_bytes = encode(self.bidder.contracts(sorted(self.tenders)))

    def _on_event(self, event: BusEvent, now: float) -> None:
        if event.kind == "wake":  # a driver completion: the executor picks it up below
            return
        if event.kind in ("alive", "gone"):
            robot = keys.robot_of(event.key)
            if robot is not None:
                self._membership(robot, event.kind == "alive", now)
            return
        try:
            msg = decode(event.payload)
        except WireError as exc:
            kind, sender = kind_of(event.payload)
            self.bad[(sender, kind)] += 1
            if self.bad[(sender, kind)] == 1:
                log.warning("dropping bad message (%s from %s on %s): %s", kind, sender, event.key, exc)
            return
        try:
            self._dispatch(msg, now)
        except Exception:  # a role bug must not take the robot down; count and go on
            self.bad[(msg.sender, type(msg).__name__)] += 1
            log.exception("handler failed for %s from %s", type(msg).__name__, msg.sender)

    def _membership(self, robot: str, alive: bool, now: float) -> None:
        if alive:
            if robot not in self.live:
                self.live.add(robot)
                self._next_announce = 0.0  # let the newcomer learn our capabilities
                for tender in self.tenders.values():  # and the truth about our orders: a
                    tender.changed_at = now  # restarted robot drops what is no longer its own
            return
        if robot == self.me.id or robot not in self.live:
            return
        self.live.discard(robot)
        log.info("robot %s left", robot)
        for tender in self.tenders.values():
            tender.on_robot_lost(robot, now)
        for order_id, owner in list(self.claimed_by.items()):
            if owner == robot:
                self._maybe_take_over(order_id, now)

    def _maybe_take_over(self, order_id: str, now: float) -> None:
        order = self.orders[order_id]
        new = tenderer_of(order_id, self.live)
        self.claimed_by[order_id] = new or ""
        if new != self.me.id or order_id in self.tenders:
            return
        held = self._collect_contracts(order_id)
        log.info("taking over order %s (%d jobs held by live robots)", order_id,
                 sum(1 for j in order.jobs if j.job_id in held))
        self.tenders[order_id] = OrderTender.take_over(order, self.me.id, held, self.next_id, timing=self.timing,
                                                      credit_xi=self.fleet.credit.xi,
                                                      credit_beta=self.fleet.credit.beta,
                                                      credit_initial=self.fleet.credit.initial)

    def _improve(self, order_id: str, tender: OrderTender, live_caps: dict[str, Capabilities], now: float) -> None:
        """The improvement step for an allocated order: transfers between robots (roles/improve.py)."""
        assert self.bus is not None
        lists = query_contracts(self.bus, self.fleet.name, self.live)
        lists[self.me.id] = self.bidder.contracts()
        if set(lists) < set(live_caps):  # somebody did not answer: leave the plan as it is
            tender.start_transfers([], now)
            return
        t0 = self.clock()
        transfers = plan_transfers(order_id, live_caps, lists, self.fleet.metric, self.bidder.rng,
                                   cost_fn=self.cost_fn)
        log.info("order %s: improvement step proposes %d transfers (%.2f s)", order_id, len(transfers),
                 self.clock() - t0)
        tender.start_transfers(transfers, self.clock())

    def _collect_contracts(self, order_id: str) -> dict[str, str]:
        """job -> robot for one order, from every live robot's contracts queryable and our list."""
        assert self.bus is not None
        lists = query_contracts(self.bus, self.fleet.name, self.live)
        lists[self.me.id] = self.bidder.contracts()
        held: dict[str, str] = {}
        for robot, msg in sorted(lists.items()):
            for h in msg.contracts:
                if h.order_id == order_id:
                    held.setdefault(h.job.job_id, robot)
        return held

    def _dispatch(self, msg: Msg, now: float) -> None:
        match msg:
            case Capabilities():
                self.caps[msg.robot] = msg
            case Order():
                self._on_order(msg, now)
            case CallForBids():
                if self.claimed_by.get(msg.order_id, msg.tenderer) == msg.tenderer:
                    reply = self.bidder.on_cfp(msg)
                    self._send([Send("reply", msg.order_id, reply)])
            case Award():
                rightful = self.claimed_by.get(msg.order_id) in (None, msg.sender)
                reply = self.bidder.on_award(msg, tenderer_ok=rightful)
                self._send([Send("reply", msg.order_id, reply)])
            case Cancel():
                if msg.robot == self.me.id:
                    self.bidder.on_cancel(msg)
            case OrderState():
                self.bidder.on_state(msg)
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
                self.awarded_seen.setdefault(msg.order_id, set()).add(msg.job_id)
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

    def _on_order(self, order: Order, now: float) -> None:
        if order.order_id in self.orders:
            return  # duplicate (the feeder repeats until the order is taken)
        self.orders[order.order_id] = order
        tenderer = tenderer_of(order.order_id, self.live)
        self.claimed_by[order.order_id] = tenderer or ""
        if tenderer == self.me.id:
            log.info("tendering order %s (%d jobs)", order.order_id, len(order.jobs))
            self.tenders[order.order_id] = OrderTender(order=order, me=self.me.id, next_id=self.next_id,
                                                       timing=self.timing, credit_xi=self.fleet.credit.xi,
                                                       credit_beta=self.fleet.credit.beta,
                                                       credit_initial=self.fleet.credit.initial)

    def run(self, stop: object | None = None, max_s: float | None = None) -> None:
        """Run until ``stop.is_set()`` (a threading/multiprocessing Event) or ``max_s``."""
        t0 = time.monotonic()
        self.open()
        try:
            while not (stop is not None and stop.is_set()):  # type: ignore[attr-defined]
                if max_s is not None and time.monotonic() - t0 > max_s:
                    break
                self.step()
        finally:
            self.close()
