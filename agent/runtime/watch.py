"""What ``tendernet top`` shows: a fleet's robots, its orders and its message rates, as one snapshot.

Pure bookkeeping: the command (agent/cli/top.py) feeds it what a peer sees (announcements,
the tenderers' order states, the robots' contracts answers, the twin's body states and
clock, and the key of every message that flows) and renders :meth:`FleetWatch.snapshot`.
Nothing here acts on the fleet, and every table is bounded: rates are kept per channel
(a fixed set, from the key's shape: ``keys.channel_of``), orders up to :data:`MAX_ORDERS`.

An order's stage is derived, not reported: **accepted** (its tenderer published a
state), **allocated** (no job left in the pool), **picking** (a job is executing or
done), **delivered** (every job done), or **unassignable** jobs counted beside.  Its
lead time runs from when this watcher first saw it to when it was delivered, on the
twin's clock when there is one (simulated seconds), else on the wall clock.

**Customer orders.**  A feeder (``tendernet order ORDERS.jsonl``, ``run``) tenders the
customer orders due together as one fleet order (``batch00001``) and names each job's
customer order in it (``JobSpec.customer``).  The watcher learns which jobs serve which
customer order from every job it sees: the fleet orders it hears submitted (:meth:`FleetWatch.order`)
and the robots' contracts (which hold the jobs, so a watcher started late learns them as
they are awarded).  A customer order goes through the same stages, over its own jobs:
accepted, allocated (every job held), picking, delivered; its lead time runs from when its
jobs were first seen to its last job done.
"""

from __future__ import annotations

import threading
from collections import Counter, deque
from dataclasses import dataclass, field

from tendernet.protocol import keys
from tendernet.protocol.messages import Capabilities, Contracts, DriveState, Order, OrderState

RATE_WINDOW_S = 5.0  # message rates are averaged over this many seconds
MAX_ORDERS = 10_000  # orders remembered (the oldest delivered are forgotten first)
MAX_JOBS_KNOWN = 200_000  # job -> customer order entries remembered (the oldest forgotten first)
CHANNELS = ("alive", "caps", "contracts", "to", "order", "news", "drive", "body", "clock", "up", "?")


@dataclass(frozen=True)
class RobotRow:
    robot: str
    live: bool
    state: str  # down, idle, driving, arm, executing (no twin), charging
    current: str  # order/job being executed, or "-"
    queue: int  # open contracts, the current one included
    done: int
    battery: float | None  # state of charge 0..1, if the robot announces one
    credit: str


@dataclass(frozen=True)
class OrderRow:
    order_id: str
    tenderer: str
    stage: str  # accepted, allocated, picking, delivered
    jobs: int
    done: int
    unassignable: int
    lead_s: float | None  # first seen -> delivered


@dataclass(frozen=True)
class Snapshot:
    robots: list[RobotRow]
    orders: list[OrderRow]
    stages: dict[str, int]  # stage -> orders
    lead_p50_s: float | None
    lead_max_s: float | None
    rates: dict[str, float]  # channel -> messages per second
    clock: float | None  # the twin's simulated time, if a twin is live
    clock_name: str  # "sim s" or "wall s"
    # customer orders (JobSpec.customer), if the fleet orders carry them: rows, stages, lead times
    customers: list[OrderRow] = field(default_factory=list)
    customer_stages: dict[str, int] = field(default_factory=dict)
    customer_lead_p50_s: float | None = None
    customer_lead_max_s: float | None = None


@dataclass
class _Seen:
    first: float
    delivered: float | None = None
    row: OrderRow | None = None  # its last row: a delivered order stays shown after robots prune it


@dataclass
class FleetWatch:
    robots: list[str]
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _ticks: deque = field(default_factory=deque)  # (wall second, Counter of channels)
    _bodies: dict[str, DriveState] = field(default_factory=dict)
    _clock: float | None = None
    _orders: dict[str, _Seen] = field(default_factory=dict)
    _since: float | None = None  # when the first message was counted: a young watch averages over less
    _customer_of: dict[str, str] = field(default_factory=dict)  # job -> its customer order
    _customers: dict[str, _Seen] = field(default_factory=dict)
    _learned_at: dict[str, float] = field(default_factory=dict)  # customer order -> when its jobs were seen

    # --- fed from Zenoh callbacks (any thread) ---------------------------------------------

    def count(self, key: str, now: float) -> None:
        """One message seen on ``key`` at wall time ``now``."""
        channel = keys.channel_of(key)
        channel = channel if channel in CHANNELS else "?"
        second = int(now)
        with self._lock:
            if self._since is None:
                self._since = now
            if not self._ticks or self._ticks[-1][0] != second:
                self._ticks.append((second, Counter()))
                while self._ticks and self._ticks[0][0] < second - RATE_WINDOW_S:
                    self._ticks.popleft()
            self._ticks[-1][1][channel] += 1

    def body(self, state: DriveState) -> None:
        if state.robot in self.robots:
            with self._lock:
                self._bodies[state.robot] = state
                self._clock = max(self._clock or 0.0, state.t)

    def clock(self, t: float) -> None:
        with self._lock:
            self._clock = max(self._clock or 0.0, t)

    def order(self, msg: Order) -> None:
        """A fleet order submitted: learn which customer order each of its jobs serves."""
        with self._lock:
            t = self._clock
            for j in msg.jobs:
                if j.customer is not None:
                    self._learn(j.job_id, j.customer, t)

    def _learn(self, job_id: str, customer: str, t: float | None) -> None:
        if job_id not in self._customer_of:
            self._customer_of[job_id] = customer
            if t is not None:
                self._learned_at.setdefault(customer, t)
            while len(self._customer_of) > MAX_JOBS_KNOWN:  # bounded: the oldest first
                self._customer_of.pop(next(iter(self._customer_of)))

    # --- the view ----------------------------------------------------------------------------

    def rates(self, now: float) -> dict[str, float]:
        with self._lock:
            total: Counter = Counter()
            for second, counts in self._ticks:
                if second >= now - RATE_WINDOW_S:
                    total.update(counts)
            span = min(RATE_WINDOW_S, max(now - self._since, 1.0)) if self._since is not None else RATE_WINDOW_S
        return {c: n / span for c, n in sorted(total.items())}

    def snapshot(self, now: float, live: set[str], caps: dict[str, Capabilities],
                 contracts: dict[str, Contracts], states: dict[str, OrderState],
                 twin_live: bool = False) -> Snapshot:
        with self._lock:
            bodies = dict(self._bodies)
            clock = self._clock if twin_live else None
        t = clock if clock is not None else now
        robots = [self._robot_row(r, r in live, caps.get(r), contracts.get(r), bodies.get(r) if twin_live else None)
                  for r in self.robots]
        orders = self._order_rows(t, contracts, states)
        stages = Counter(o.stage for o in orders)
        leads = sorted(o.lead_s for o in orders if o.lead_s is not None)
        with self._lock:
            customers = self._customer_rows(t, contracts, states)
        c_leads = sorted(o.lead_s for o in customers if o.lead_s is not None)
        return Snapshot(robots, orders, dict(stages), leads[len(leads) // 2] if leads else None,
                        leads[-1] if leads else None, self.rates(now), clock,
                        "sim s" if clock is not None else "wall s", customers,
                        dict(Counter(o.stage for o in customers)), c_leads[len(c_leads) // 2] if c_leads else None,
                        c_leads[-1] if c_leads else None)

    def _customer_rows(self, t: float, contracts: dict[str, Contracts],
                       states: dict[str, OrderState]) -> list[OrderRow]:
        """Customer orders over their own jobs (the module docstring); the lock is held."""
        done: set[str] = set()
        held: set[str] = set()
        executing: set[str] = set()
        for c in contracts.values():
            first_open = True
            for h in c.contracts:
                if h.job.customer is not None:
                    self._learn(h.job.job_id, h.job.customer, t)
                held.add(h.job.job_id)
                if h.done:
                    done.add(h.job.job_id)
                elif first_open:
                    first_open = False
                    if c.executing:
                        executing.add(h.job.job_id)
        tenderer: dict[str, str] = {}
        unassignable: set[str] = set()
        for st in states.values():
            for j in (*st.assigned, *st.pool, *st.pending):
                tenderer[j] = st.tenderer
            held |= set(st.assigned)
            unassignable |= set(st.unassignable)
            for j in st.unassignable:
                tenderer[j] = st.tenderer
        jobs_of: dict[str, list[str]] = {}
        for j, customer in self._customer_of.items():
            jobs_of.setdefault(customer, []).append(j)
        rows = []
        for cid, js in jobs_of.items():
            todo = [j for j in js if j not in unassignable]
            n_done = sum(j in done for j in todo)
            seen = self._customers.get(cid)
            if seen is not None and seen.delivered is not None:  # robots forget done jobs; it stays delivered
                n_done = len(todo)
            if todo and n_done == len(todo):
                stage = "delivered"
            elif n_done or any(j in executing for j in todo):
                stage = "picking"
            elif todo and all(j in held for j in todo):
                stage = "allocated"
            else:
                stage = "accepted"
            if seen is None:
                seen = self._customers[cid] = _Seen(first=self._learned_at.get(cid, t))
            if stage == "delivered" and seen.delivered is None:
                seen.delivered = t
            lead = seen.delivered - seen.first if seen.delivered is not None else None
            seen.row = OrderRow(cid, next((tenderer[j] for j in js if j in tenderer), "-"), stage, len(js), n_done,
                                len(js) - len(todo), lead)
            rows.append(seen.row)
        if len(self._customers) > MAX_ORDERS:  # bounded: the oldest delivered first, else the oldest
            victims = sorted(self._customers,
                             key=lambda o: (self._customers[o].delivered is None, self._customers[o].first))
            for cid in victims[: len(self._customers) - MAX_ORDERS]:
                del self._customers[cid]
        return sorted(rows, key=lambda r: (self._customers[r.order_id].first if r.order_id in self._customers
                                           else t, r.order_id))

    @staticmethod
    def _robot_row(robot: str, live: bool, cap: Capabilities | None, held: Contracts | None,
                   body: DriveState | None) -> RobotRow:
        if not live or held is None:
            return RobotRow(robot, False, "down", "-", 0, 0, None, "-")
        open_ = [h for h in held.contracts if not h.done]
        # the customer order the job serves, when the feeder named one, else the fleet order
        current = f"{open_[0].job.customer or open_[0].order_id}/{open_[0].job.job_id}" \
            if open_ and held.executing else "-"
        if body is not None:
            state = {"moving": "driving", "dwell": "arm"}.get(body.mode, "idle")
        else:
            state = "executing" if held.executing else "idle"
        battery = cap.soc if cap is not None else None
        credit = " ".join(f"{k}={v:.3g}" for k, v in sorted(held.credit.items())) or "initial"
        return RobotRow(robot, True, state, current, len(open_), len(held.contracts) - len(open_), battery, credit)

    def _order_rows(self, t: float, contracts: dict[str, Contracts], states: dict[str, OrderState]) -> list[OrderRow]:
        jobs: dict[str, set[str]] = {}
        done: dict[str, set[str]] = {}
        executing: set[str] = set()
        for c in contracts.values():
            first_open = True
            for h in c.contracts:
                jobs.setdefault(h.order_id, set()).add(h.job.job_id)
                if h.done:
                    done.setdefault(h.order_id, set()).add(h.job.job_id)
                elif first_open:
                    first_open = False
                    if c.executing:
                        executing.add(h.order_id)
        rows = []
        current = set(states) | set(jobs)
        for oid in sorted(current):
            st = states.get(oid)
            all_jobs = set(jobs.get(oid, ()))
            unassignable = 0
            if st is not None:
                all_jobs |= set(st.assigned) | set(st.pool) | set(st.pending)
                unassignable = len(st.unassignable)
            finished = done.get(oid, set()) & all_jobs
            if all_jobs and finished == all_jobs and (st is None or not st.pool):
                stage = "delivered"
            elif finished or oid in executing:
                stage = "picking"
            elif st is not None and not st.pool and not st.pending:
                stage = "allocated"
            else:
                stage = "accepted"
            seen = self._orders.get(oid)
            if seen is None:
                seen = self._orders[oid] = _Seen(first=t)
                self._forget_old()
            if stage == "delivered" and seen.delivered is None:
                seen.delivered = t
            lead = seen.delivered - seen.first if seen.delivered is not None else None
            seen.row = OrderRow(oid, st.tenderer if st is not None else "-", stage, len(all_jobs), len(finished),
                                unassignable, lead)
            rows.append(seen.row)
        rows += [s.row for oid, s in self._orders.items() if oid not in current and s.row is not None]
        return sorted(rows, key=lambda r: (s.first if (s := self._orders.get(r.order_id)) else t, r.order_id))

    def _forget_old(self) -> None:
        if len(self._orders) > MAX_ORDERS:  # the oldest delivered first, else the oldest
            victims = sorted(self._orders, key=lambda o: (self._orders[o].delivered is None, self._orders[o].first))
            for oid in victims[: len(self._orders) - MAX_ORDERS]:
                del self._orders[oid]
