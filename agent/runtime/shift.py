"""A warehouse shift: customer orders fed to a running fleet on the twin's clock, and what it did.

:func:`shift_jobs` turns customer orders into the jobs a fleet's robots can carry
(agent/warehouse/jobs.py, on the layout's classified storage), as they go on the wire;
:class:`TwinClock` follows the twin's simulated clock on the bus.  :class:`OrderFeed`
submits each customer order (docs/order-format.md) once the twin's simulated clock has
passed its ``arrival_s``, counted from when the feed started: its jobs (one pick-by-order
job, or several when it was split) go in one fleet order, together with every other order
due at the same moment (one task pool, section 3.2.3).  :func:`shift_report` reads the
twin's ground-truth event log afterwards: when each order was delivered (the last place of
its last job), lead times, what every robot spent its time on, the pieces picked,
contacts: pure bookkeeping over typed events (protocol/twinlog.py).

``tendernet order`` feeds a running fleet with these (agent/runtime/fleetctl.py);
``tendernet run``, the one-shot shift that starts its own twin and fleet, is an
application over them (agent/warehouse/shiftrun.py).
"""

from __future__ import annotations

import threading
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field

import msgspec
import numpy as np

from tendernet.agent.planning.jobs import default_loaded
from tendernet.agent.runtime.feeder import job_spec
from tendernet.agent.warehouse.catalogue import WarehouseError, load_catalogue
from tendernet.agent.warehouse.jobs import Job, fleet_limits, lower_bound, orders_jobs
from tendernet.agent.warehouse.storage import classified_storage
from tendernet.protocol import keys
from tendernet.protocol.fleet import FleetConfig
from tendernet.protocol.messages import Clock, JobSpec, WireError, decode
from tendernet.protocol.orders import Order as CustomerOrder
from tendernet.protocol.twinlog import TwinEvent

ARM_KINDS = ("pick", "place")


@dataclass
class ShiftJobs:
    jobs: list[Job]
    by_order: dict[str, list[JobSpec]]  # customer order -> its jobs, as they go on the wire
    job_order: dict[str, str]  # job id -> customer order
    lower_bound_s: float


def shift_jobs(orders: list[CustomerOrder], config: FleetConfig, layout: str, stations: int = 4) -> ShiftJobs:
    """The orders as pick-by-order jobs on ``layout``'s classified storage, sized for the fleet's robots."""
    catalogue = load_catalogue()
    storage = classified_storage(catalogue, layout, stations)
    limits = fleet_limits([dict(r.capabilities) for r in config.robots])
    jobs = orders_jobs(orders, catalogue, storage, limits)
    by_order: dict[str, list[JobSpec]] = {}
    for j in jobs:  # each job names its customer order: top follows customer orders, not batches
        by_order.setdefault(j.order, []).append(msgspec.structs.replace(job_spec(j.task), customer=j.order))
    job_order = {j.task.id: j.order for j in jobs}
    if len(job_order) != len(jobs):  # an order named like another's split part ("o1" split into "o1.1")
        dup = sorted({j.task.id for j in jobs if sum(k.task.id == j.task.id for k in jobs) > 1})
        raise WarehouseError(f"job ids collide: {', '.join(dup[:5])} (rename the orders)")
    speed_loaded = max(default_loaded(r.speed, r.speed_loaded) for r in config.robots)
    return ShiftJobs(jobs, by_order, job_order, lower_bound(jobs, len(config.robots), speed_loaded))


class TwinClock:
    """The twin's simulated time as last heard (None until then), from its clock key."""

    def __init__(self, bus, fleet: str) -> None:
        self._t: float | None = None
        self._lock = threading.Lock()
        bus.subscribe(keys.twin_clock(fleet), self._on_clock)

    def _on_clock(self, key: str, payload: bytes) -> None:  # a Zenoh thread: store only
        try:
            msg = decode(payload)
        except WireError:
            return
        if isinstance(msg, Clock) and msg.sender == keys.TWIN:
            with self._lock:
                self._t = msg.t if self._t is None else max(self._t, msg.t)

    def now(self) -> float | None:
        with self._lock:
            return self._t


@dataclass
class OrderFeed:
    """Submit customer orders at their arrival times on the twin's clock (bounded by the order list)."""

    orders: list[CustomerOrder]
    jobs: dict[str, list[JobSpec]]  # customer order id -> its jobs
    submit: Callable[[str, list[JobSpec]], None]  # (order id, jobs) -> submitted to the fleet
    t0: float | None = None  # the twin's time when the feed started
    submitted_at: dict[str, float] = field(default_factory=dict)  # order -> twin time it was submitted
    fleet_order: dict[str, str] = field(default_factory=dict)  # customer order -> the fleet order it went in
    _next: int = 0
    _batches: int = 0
    _unacked: dict[str, tuple[list[JobSpec], float]] = field(default_factory=dict)  # fleet order -> jobs, sent at
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        self.orders = sorted(self.orders, key=lambda o: (o.arrival_s, o.id))

    def pump(self, twin_t: float | None, wall: float | None = None) -> int:
        """Submit what is due at twin time ``twin_t`` (None: the twin's clock not heard yet); how many.

        ``wall``: the wall clock now, remembered for :meth:`resend`.
        """
        if twin_t is None:
            return 0
        with self._lock:
            if self.t0 is None:
                self.t0 = twin_t
            due = []
            while self._next < len(self.orders) and self.orders[self._next].arrival_s <= twin_t - self.t0:
                due.append(self.orders[self._next])
                self._next += 1
            if not due:
                return 0
            # Orders due together are tendered together, as one task pool: tendered one by one,
            # their rounds would all run at once against the same empty lists, and the robots
            # nearest the shelves would win everything (a shift of 20 orders at t = 0 left one
            # of four robots idle at 2.85 x the lower bound; as one pool, 1.1-1.4 x).
            self._batches += 1
            fleet_order = due[0].id if len(due) == 1 else f"batch{self._batches:05d}"
            jobs = [j for o in due for j in self.jobs[o.id]]
            self.submit(fleet_order, jobs)
            self._unacked[fleet_order] = (jobs, wall if wall is not None else 0.0)
            for o in due:
                self.submitted_at[o.id] = twin_t
                self.fleet_order[o.id] = fleet_order
            return len(due)

    def resend(self, taken: Callable[[str], bool], wall: float, every_s: float = 1.0) -> int:
        """Submit again every fleet order no tenderer has taken yet, ``every_s`` after the last send.

        An order is only accepted once a tenderer publishes its state; until then it may have
        been lost on the way (a flood of 300 orders in 15 s lost one that no agent ever saw),
        so the feeder repeats it, as ``FleetClient.wait_allocated`` does.  Tenderers take a
        repeated order once.  Returns how many were sent again.
        """
        n = 0
        with self._lock:
            for fleet_order, (jobs, sent) in list(self._unacked.items()):
                if taken(fleet_order):
                    del self._unacked[fleet_order]
                elif wall - sent >= every_s:
                    self.submit(fleet_order, jobs)
                    self._unacked[fleet_order] = (jobs, wall)
                    n += 1
        return n

    @property
    def unacknowledged(self) -> list[str]:
        return sorted(self._unacked)

    @property
    def done(self) -> bool:
        return self._next >= len(self.orders)

    def next_due(self) -> float | None:
        """Simulated seconds after the feed's start when the next order is due (None: all fed)."""
        return self.orders[self._next].arrival_s if not self.done else None


@dataclass(frozen=True)
class Utilisation:
    driving_s: float
    arm_s: float
    charging_s: float
    idle_s: float

    def shares(self) -> dict[str, float]:
        total = self.driving_s + self.arm_s + self.charging_s + self.idle_s
        return {k: (v / total if total > 0 else 0.0) for k, v in asdict(self).items()}


@dataclass(frozen=True)
class ShiftReport:
    orders: int
    delivered: int
    completion_s: float  # the first arrival to the last delivery, simulated seconds
    lead_p50_s: float
    lead_p95_s: float
    lead_max_s: float
    orders_per_hour: float
    pieces_ordered: int
    pieces_picked: int
    pieces_placed: int
    picks_repeated: int  # pick commands of one job at one point done more than once (should be 0)
    undelivered: list[str]
    utilisation: dict[str, Utilisation]
    contacts: int
    lead_s: dict[str, float]

    def as_dict(self) -> dict:
        out = asdict(self)
        out["utilisation"] = {r: {**asdict(u), "shares": u.shares()} for r, u in self.utilisation.items()}
        return out


def _intervals(events: Iterable[TwinEvent]) -> dict[str, list[tuple[float, float, str, str]]]:
    """Per robot: (start, end, what, job) of every command that finished; what = goto, pick, place, charge."""
    started: dict[tuple[str, str], tuple[float, str, str]] = {}
    out: dict[str, list[tuple[float, float, str, str]]] = {}
    for e in events:
        key = (e.robot, e.cmd_id)
        if e.kind in ("goto", "pick", "place", "charge"):
            started.setdefault(key, (e.t, e.kind, e.job_id))
        elif e.kind in ("arrived", "done", "charged") and key in started:
            t, what, job = started.pop(key)
            out.setdefault(e.robot, []).append((t, e.t, what, job))
    return out


def _percentile(values: list[float], q: float) -> float:
    return float(np.percentile(values, q)) if values else 0.0


def shift_report(events: list[TwinEvent], orders: list[CustomerOrder], job_order: dict[str, str],
                 submitted_at: dict[str, float], robots: list[str]) -> ShiftReport:
    """What the shift did, from the twin's event log.

    ``job_order``: job id -> customer order; ``submitted_at``: order -> the twin time it
    was fed (its arrival).  An order is delivered when every one of its jobs has had its
    last place done; its lead time runs from its arrival to then.
    """
    spans = _intervals(events)
    last_place: dict[str, float] = {}
    picked = placed = repeated = 0
    seen_picks: set[tuple[str, str, str]] = set()
    for items in spans.values():
        for _t, end, what, job in items:
            if what == "place" and job:
                last_place[job] = max(last_place.get(job, 0.0), end)
    by_cmd = {(e.robot, e.cmd_id): e for e in events if e.kind in ARM_KINDS}
    for e in events:
        if e.kind == "done" and (e.robot, e.cmd_id) in by_cmd:
            cmd = by_cmd[(e.robot, e.cmd_id)]  # the pick or place this done finishes
            mark = (cmd.job_id, cmd.kind, f"{cmd.x:.1f},{cmd.y:.1f}")
            if cmd.kind == "pick":
                if mark in seen_picks:
                    repeated += 1
                seen_picks.add(mark)
                picked += cmd.pieces
            else:
                placed += cmd.pieces
    jobs_of: dict[str, list[str]] = {}
    for job, order in job_order.items():
        jobs_of.setdefault(order, []).append(job)
    lead: dict[str, float] = {}
    undelivered = []
    for o in orders:
        js = jobs_of.get(o.id, [])
        if o.id in submitted_at and js and all(j in last_place for j in js):
            lead[o.id] = max(last_place[j] for j in js) - submitted_at[o.id]
        else:
            undelivered.append(o.id)
    start = min(submitted_at.values(), default=0.0)
    end = max((last_place[j] for j in last_place), default=start)
    completion = max(end - start, 0.0)
    util = {}
    for r in robots:
        busy = {"goto": 0.0, "pick": 0.0, "place": 0.0, "charge": 0.0}
        for t, t_end, what, _job in spans.get(r, []):
            busy[what] += max(min(t_end, end) - max(t, start), 0.0)
        driving, arm, charging = busy["goto"], busy["pick"] + busy["place"], busy["charge"]
        util[r] = Utilisation(driving, arm, charging, max(completion - driving - arm - charging, 0.0))
    leads = list(lead.values())
    return ShiftReport(
        orders=len(orders), delivered=len(lead), completion_s=completion, lead_p50_s=_percentile(leads, 50),
        lead_p95_s=_percentile(leads, 95), lead_max_s=max(leads, default=0.0),
        orders_per_hour=len(lead) / (completion / 3600.0) if completion > 0 else 0.0,
        pieces_ordered=sum(ln.qty for o in orders for ln in o.lines), pieces_picked=picked, pieces_placed=placed,
        picks_repeated=repeated, undelivered=undelivered, utilisation=util,
        contacts=sum(1 for e in events if e.kind == "contact"), lead_s=lead)
