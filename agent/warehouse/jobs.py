"""Jobs from orders (pick by order): one order becomes one multi-stop job, split when it does not fit.

A job (``protocol.instance.Task`` with ``stops``, see ``protocol.types.Stop``) starts at
its first pick point ``at`` (dwell ``service_s``), visits its other pick points in its
``stops``, and ends at its last stop, a drop-off station in the picking area, where the
arm places every piece.  The order of the pick points is the shortest internal route
(:func:`~tendernet.agent.warehouse.route.best_route`: exact Held-Karp up to 15 points,
travel costs around the shelves from the storage's matrix); the planner prices only the
approach to ``at`` and sequences whole jobs.

Dwell (the arm): ``qty x pick_s`` of the SKU at each pick point, ``pieces x
place_s_per_piece`` at the station.

Splitting: an order whose goods exceed the robot's payload (kg) or tote (litres of
packed product), or which has more pick points than one job may carry
(``MAX_STOPS``), is cut along its own shortest route into consecutive jobs, each filled
piece by piece until the next piece would not fit, so a split order's jobs are each
compact.  A single piece larger than the limits is an error (no robot could carry it).

Requirements (formula (4)): each job ``requires`` ``pick`` 1 (an arm), ``payload_kg`` (its
goods' mass) and ``tote_l`` (their volume); a robot may bid for it only if its
``capabilities`` carry at least as much of each.

The lower bound of a set of jobs (:func:`lower_bound`): the arm's dwell and the internal
routes at the loaded speed, shared over the robots; no plan finishes sooner (Figure 13's
bound, and ``tendernet run``'s).

Pure: orders, the catalogue, the storage (with its travel costs) and the limits in; jobs out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tendernet.agent.warehouse.catalogue import Catalogue, Sku, WarehouseError
from tendernet.agent.warehouse.route import best_route
from tendernet.agent.warehouse.storage import Storage
from tendernet.protocol.instance import MAX_TASKS, Instance, Robot, Task, check_instance
from tendernet.protocol.orders import Order
from tendernet.protocol.types import ID_MAX, MAX_STOPS, Stop

PAYLOAD = "payload_kg"
TOTE = "tote_l"
ARM = "pick"  # a robot with an arm that picks pieces (a bare chassis has none)
KIND = "pick"
MAX_PICKS = MAX_STOPS  # `at` plus MAX_STOPS - 1 further picks, plus the drop-off: MAX_STOPS stops


@dataclass(frozen=True)
class Limits:
    """What one robot carries on one trip: the mass and packed volume of goods, pick points per job."""

    payload_kg: float = math.inf
    tote_l: float = math.inf
    max_picks: int = MAX_PICKS

    def __post_init__(self) -> None:
        if not (self.payload_kg > 0 and self.tote_l > 0):
            raise WarehouseError(f"limits must be > 0 (payload {self.payload_kg:g} kg, tote {self.tote_l:g} l)")
        if not 1 <= self.max_picks <= MAX_PICKS:
            raise WarehouseError(f"max_picks must be in 1..{MAX_PICKS}, got {self.max_picks}")


def fleet_limits(capabilities: list[dict[str, float]]) -> Limits:
    """The smallest payload and tote among the robots that have one, so any such robot can take any job.

    A robot without ``payload_kg`` / ``tote_l`` counts as 0 under formula (4) and bids for
    no job; a fleet where no robot has one cannot carry goods at all.
    """
    out = {}
    for key in (PAYLOAD, TOTE):
        have = [c[key] for c in capabilities if c.get(key, 0) > 0]
        if not have:
            raise WarehouseError(f"no robot of the fleet has a {key!r} capability: it cannot carry goods")
        out[key] = min(have)
    return Limits(payload_kg=out[PAYLOAD], tote_l=out[TOTE])


@dataclass(frozen=True)
class Job:
    """A job and what it costs inside: the internal route (m, first pick to the station) and the arm's dwell."""

    task: Task
    order: str
    route_m: float
    dwell_s: float
    pieces: int
    mass_kg: float
    volume_l: float


def _fits(mass: float, vol: float, limits: Limits) -> bool:
    return mass <= limits.payload_kg + 1e-9 and vol <= limits.tote_l + 1e-9


def _room(cap: float, used: float, per: float) -> int | float:
    """Pieces of ``per`` each that still fit under ``cap`` with ``used`` taken (inf: no limit)."""
    return math.inf if math.isinf(cap) else math.floor((cap - used) / per + 1e-9)


def _split(order: Order, skus: dict[str, Sku], storage: Storage, limits: Limits) -> list[list[tuple[str, int]]]:
    """The order's lines cut into trips that fit ``limits``, along the order's own shortest route."""
    lines = [(ln.sku, ln.qty) for ln in order.lines]
    mass = sum(skus[s].mass_kg * q for s, q in lines)
    vol = sum(skus[s].volume_l * q for s, q in lines)
    if _fits(mass, vol, limits) and len(lines) <= limits.max_picks:
        return [lines]
    rows = [storage.row[s] for s, _ in lines]
    seq, _, _ = best_route(storage.dist, rows, storage.station_rows())
    qty = dict(lines)
    by_row = {storage.row[s]: s for s, _ in lines}
    trips: list[list[tuple[str, int]]] = []
    cur: list[tuple[str, int]] = []
    m = v = 0.0
    for r in seq:
        sku = by_row[r]
        item, left = skus[sku], qty[sku]
        while left:
            if len(cur) == limits.max_picks:
                trips.append(cur)
                cur, m, v = [], 0.0, 0.0
            room = min(left, _room(limits.payload_kg, m, item.mass_kg), _room(limits.tote_l, v, item.volume_l))
            if room <= 0:
                trips.append(cur)
                cur, m, v = [], 0.0, 0.0
                continue
            room = int(room)
            cur.append((sku, room))
            m, v, left = m + room * item.mass_kg, v + room * item.volume_l, left - room
    if cur:
        trips.append(cur)
    return trips


def order_jobs(order: Order, catalogue: Catalogue, storage: Storage, limits: Limits = Limits(),
               wave: int = 0, skus: dict[str, Sku] | None = None) -> list[Job]:
    """One order as its jobs (one, unless it must be split); see the module docstring."""
    skus = catalogue.sku_map() if skus is None else skus
    for k, ln in enumerate(order.lines):
        item = skus.get(ln.sku)
        if item is None or ln.sku not in storage.row:
            raise WarehouseError(f"order {order.id!r}: unknown SKU {ln.sku!r} - at `$.lines[{k}].sku`")
        if not _fits(item.mass_kg, item.volume_l, limits):
            raise WarehouseError(f"order {order.id!r}: one piece of {ln.sku} ({item.mass_kg:g} kg, "
                                 f"{item.volume_l:g} l) exceeds a robot's payload {limits.payload_kg:g} kg "
                                 f"or tote {limits.tote_l:g} l")
    trips = _split(order, skus, storage, limits)
    place = catalogue.place_s_per_piece
    jobs = []
    for k, trip in enumerate(trips):
        tid = order.id if len(trips) == 1 else f"{order.id}.{k + 1}"
        if len(tid) > ID_MAX:
            raise WarehouseError(f"order id {order.id!r} too long to name its {len(trips)} jobs")
        qty = dict(trip)
        by_row = {storage.row[s]: s for s, _ in trip}
        seq, end, length = best_route(storage.dist, list(by_row), storage.station_rows())
        picks = [by_row[r] for r in seq]
        pieces = sum(qty.values())
        dwell = [qty[s] * skus[s].pick_s for s in picks]
        first = storage.slots[picks[0]]
        stops = [Stop(at=storage.slots[s].at, service_s=round(d, 6), pieces=qty[s])
                 for s, d in zip(picks[1:], dwell[1:], strict=True)]
        station = storage.points[end]
        stops.append(Stop(at=(float(station[0]), float(station[1])), service_s=round(pieces * place, 6),
                          pieces=pieces))
        mass = sum(skus[s].mass_kg * q for s, q in trip)
        vol = sum(skus[s].volume_l * q for s, q in trip)
        task = Task(id=tid, at=first.at, kind=KIND, service_s=round(dwell[0], 6), pieces=qty[picks[0]], stops=stops,
                    wave=wave,
                    requires={ARM: 1, PAYLOAD: round(mass, 6), TOTE: round(vol, 6)})
        jobs.append(Job(task=task, order=order.id, route_m=length, dwell_s=sum(dwell) + pieces * place,
                        pieces=pieces, mass_kg=mass, volume_l=vol))
    return jobs


def orders_jobs(orders: list[Order], catalogue: Catalogue, storage: Storage, limits: Limits = Limits(),
                wave_s: float | None = None) -> list[Job]:
    """Every order's jobs, in order.  ``wave_s``: orders arriving in the same ``wave_s`` window
    share a wave (``arrival_s // wave_s``); None: one wave, everything known at once."""
    skus = catalogue.sku_map()
    jobs: list[Job] = []
    for o in orders:
        wave = 0 if not wave_s else int(o.arrival_s // wave_s)
        jobs.extend(order_jobs(o, catalogue, storage, limits, wave, skus))
    if len(jobs) > MAX_TASKS:
        raise WarehouseError(f"{len(orders)} orders make {len(jobs)} jobs, more than an instance holds ({MAX_TASKS})")
    return jobs


def lower_bound(jobs: list[Job], n_robots: int, speed_loaded: float) -> float:
    """(sum of each job's arm dwell + internal route / speed_loaded) / n_robots, at least the longest job.

    The internal route (first pick to the place) is driven carrying the goods, so at the
    loaded speed (Table 7); the approach to a job's first pick, which a plan can make
    short, is left out, so no plan finishes sooner.
    """
    each = np.array([j.dwell_s + j.route_m / speed_loaded for j in jobs])
    return float(max(each.sum() / n_robots, each.max(initial=0.0)))


def order_tasks(orders: list[Order], catalogue: Catalogue, storage: Storage, limits: Limits = Limits(),
                wave_s: float | None = None) -> list[Task]:
    """The orders' jobs as planning tasks (what an instance file lists)."""
    return [j.task for j in orders_jobs(orders, catalogue, storage, limits, wave_s)]


def orders_instance(name: str, robots: list[Robot], jobs: list[Job], storage: Storage,
                    source: str = "") -> Instance:
    """An instance of the fleet's robots and the jobs, on the storage's layout (what `tendernet plan` reads)."""
    inst = Instance(name=name, robots=robots, tasks=[j.task for j in jobs], layout=storage.layout,
                    source=source[:4096], objective="makespan")
    return check_instance(inst)
