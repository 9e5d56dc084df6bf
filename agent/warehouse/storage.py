"""Classified storage (section 4.3): each SKU at a pick point in front of a shelf unit of its category.

The layout says which category each shelf unit holds (its ``category``; in
``paper-warehouse`` the same category sits in adjacent units, the most ordered nearest
the picking area).  Slotting is deterministic: the SKUs of a category, in catalogue
order, are cut into contiguous runs, one per shelf unit of that category in layout
order; a unit's SKUs are spread evenly along its long side facing the picking area, each
at a pick point ``clearance`` beyond the robot's radius from the shelf face (the paper's
safety spacing, >= 50 mm, is well inside it).  Every pick point must be reachable: on
the floor, outside every obstacle grown by the robot radius, with a path to every other
(else :class:`~tendernet.agent.warehouse.catalogue.WarehouseError`).

The drop-off is the layout's ``picking`` zone: ``stations`` points spread along its
long axis; a job ends at whichever of them gives it the shortest internal route.

Travel costs between all pick points and stations come from the one travel-cost seam,
:func:`tendernet.agent.costs.travel_costs`: paths around the shelves, what the bidders
price and the twin drives.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tendernet.agent import costs
from tendernet.agent.warehouse.catalogue import Catalogue, WarehouseError
from tendernet.protocol.errors import TendernetError

DEFAULT_LAYOUT = "paper-warehouse"
CLEARANCE_M = 0.35  # pick point to shelf face, beyond the robot radius: room for the arm to reach in


@dataclass(frozen=True)
class Slot:
    sku: str
    shelf: str
    at: tuple[float, float]


@dataclass(frozen=True)
class Storage:
    """Where every SKU is picked and where goods are placed, with the travel costs between them.

    ``points`` stacks the slots' pick points (in ``slots`` order) and then the stations;
    ``dist[i, j]`` is the travel cost between points i and j (metres).
    """

    layout: str
    slots: dict[str, Slot]
    stations: tuple[tuple[float, float], ...]
    points: np.ndarray
    dist: np.ndarray
    row: dict[str, int]  # SKU -> its row in points / dist

    def station_rows(self) -> list[int]:
        return list(range(len(self.slots), len(self.slots) + len(self.stations)))

    def row_of_station(self, at: tuple[float, float]) -> int:
        return len(self.slots) + self.stations.index(tuple(at))


def _faces(rect, towards: tuple[float, float], off: float) -> list[tuple[str, float]]:
    """The shelf's long sides, the one facing ``towards`` first: (axis along the side, offset coordinate)."""
    (x0, y0), (x1, y1) = rect.min, rect.max
    if x1 - x0 >= y1 - y0:  # long in x: the robot stands below or above it
        sides = [("x", y0 - off), ("x", y1 + off)]
        sides.sort(key=lambda s: abs(towards[1] - s[1]))
    else:
        sides = [("y", x0 - off), ("y", x1 + off)]
        sides.sort(key=lambda s: abs(towards[0] - s[1]))
    return sides


def _points_along(rect, side: tuple[str, float], k: int) -> list[tuple[float, float]]:
    axis, c = side
    (x0, y0), (x1, y1) = rect.min, rect.max
    if axis == "x":
        return [(x0 + (i + 0.5) * (x1 - x0) / k, c) for i in range(k)]
    return [(c, y0 + (i + 0.5) * (y1 - y0) / k) for i in range(k)]


def _reachable(p: tuple[float, float], boxes: np.ndarray, layout) -> bool:
    x, y = p
    r = layout.robot_radius
    (ox, oy), (w, h) = layout.origin, layout.size
    if not (ox + r <= x <= ox + w - r and oy + r <= y <= oy + h - r):
        return False
    return not bool(np.any((x > boxes[:, 0]) & (x < boxes[:, 2]) & (y > boxes[:, 1]) & (y < boxes[:, 3]))) \
        if len(boxes) else True


def classified_storage(catalogue: Catalogue, layout: str = DEFAULT_LAYOUT, stations: int = 4,
                       clearance: float = CLEARANCE_M) -> Storage:
    """Slot every SKU of ``catalogue`` on ``layout`` (a shipped name or a file); see the module docstring."""
    if stations < 1:
        raise WarehouseError(f"stations < 1 not understood ({stations})")
    try:
        roadmap = costs.roadmap(layout)
        plan = roadmap.layout
        pick_zone = plan.zone("picking")
    except TendernetError as exc:
        raise WarehouseError(f"storage: {exc}") from None
    boxes = plan.boxes()
    zx0, zy0 = pick_zone.min
    zx1, zy1 = pick_zone.max
    towards = ((zx0 + zx1) / 2, (zy0 + zy1) / 2)
    shelves: dict[str, list] = {}
    for o in plan.obstacles:
        if o.kind == "shelf" and o.category:
            shelves.setdefault(o.category, []).append(o)
    slots: dict[str, Slot] = {}
    off = plan.robot_radius + clearance
    for cat in catalogue.categories:
        skus = catalogue.of_category(cat.id)
        if not skus:
            continue
        units = shelves.get(cat.id)
        if not units:
            have = ", ".join(sorted(shelves)) or "none"
            raise WarehouseError(f"layout {plan.name!r} has no shelf of category {cat.id!r} "
                                 f"(its shelves' categories: {have})")
        for unit, run in zip(units, np.array_split(np.arange(len(skus)), len(units)), strict=True):
            if not len(run):
                continue
            for side in _faces(unit, towards, off):
                pts = _points_along(unit, side, len(run))
                if all(_reachable(p, boxes, plan) for p in pts):
                    break
            else:
                raise WarehouseError(f"layout {plan.name!r}: no reachable side of shelf {unit.id!r} for its "
                                     f"{len(run)} SKUs (robot radius {plan.robot_radius:g} m)")
            for j, p in zip(run, pts, strict=True):
                s = skus[int(j)]
                slots[s.id] = Slot(sku=s.id, shelf=unit.id, at=(round(p[0], 4), round(p[1], 4)))
    # the drop-off stations: along the picking zone's long axis, through its middle
    if zx1 - zx0 >= zy1 - zy0:
        st = [(zx0 + (i + 0.5) * (zx1 - zx0) / stations, (zy0 + zy1) / 2) for i in range(stations)]
    else:
        st = [((zx0 + zx1) / 2, zy0 + (i + 0.5) * (zy1 - zy0) / stations) for i in range(stations)]
    for p in st:
        if not _reachable(p, boxes, plan):
            raise WarehouseError(f"layout {plan.name!r}: picking station ({p[0]:g}, {p[1]:g}) is not reachable")
    stations_t = tuple((round(x, 4), round(y, 4)) for x, y in st)
    points = np.array([s.at for s in slots.values()] + list(stations_t), dtype=np.float64)
    try:
        dist = costs.travel_costs("euclidean", layout)(points)
    except TendernetError as exc:
        raise WarehouseError(f"storage: {exc}") from None
    return Storage(layout=layout, slots=slots, stations=stations_t, points=points, dist=dist,
                   row={sku: k for k, sku in enumerate(slots)})
