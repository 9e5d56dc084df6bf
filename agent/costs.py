"""The one travel-cost seam: what it costs to drive between points, C(t_j) of (5) and Dis of (8).

Planning sees only a distance matrix.  Who computes it is decided here, once, for the
three places that price travel: the offline planner (an instance with a ``layout``), each
bidder's pricing (a fleet whose twin prices by layout) and the tenderer's improvement
step (``roles/improve.py``).  They must agree, or the plan the bidders bid for is not the
plan the twin drives; one function keeps them in step.

With a layout the cost is the shortest collision-free path around its obstacles, from
the twin's own :class:`~tendernet.sim2d.roadmap.Roadmap` (the pymunk-free geometry face
of sim2d), so the twin and the bidders use the same code.  Building a roadmap runs
Floyd-Warshall over every obstacle corner, so one is cached per (layout, radius).

Jobs with stops are priced from the same function: each of the three places hands it to
:func:`tendernet.agent.planning.jobs.node_matrix`, which calls it once on the distinct
points of the jobs and folds each job's internal route (``at`` -> its stops) into the
arcs that enter it, so the internal routes follow the shelves exactly as the legs do.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache, partial

import numpy as np

from tendernet.agent.planning.distance import Metric, distance_matrix
from tendernet.sim2d.layout import load_layout
from tendernet.sim2d.roadmap import Roadmap

CostFn = Callable[[np.ndarray], np.ndarray]  # points (k, 2) -> travel costs (k, k)


@lru_cache(maxsize=32)
def roadmap(layout: str, radius: float | None = None) -> Roadmap:
    """The roadmap of a layout (shipped name or file) for a robot of ``radius``; cached."""
    return Roadmap(load_layout(layout), radius)


def travel_costs(metric: Metric, layout: str | None = None, radius: float | None = None) -> CostFn:
    """Travel costs between points: ``metric`` in the open, or shortest paths around ``layout``.

    ``radius`` grows the obstacles by the robot's radius (None = the layout's default).
    An empty layout name means no layout, as in the instance file.
    """
    if not layout:
        return partial(distance_matrix, metric=metric)
    return roadmap(layout, None if radius is None else float(radius)).distances
