"""Jobs with an internal route: a start node, an end node, a fixed internal length and dwell.

A job visits its ``at``, then each of its ``stops`` in the order given, and ends at its
last stop (``protocol.types.Stop``); a point task ends where it starts.  Planners
sequence jobs, never the points inside one, so a job stays one node of the planning
problem, with

* its start (``at``) and its end (the last stop, or ``at``);
* its internal length: the path ``at -> stop_1 -> ... -> stop_k`` under the travel costs
  (the instance's metric, or paths around a layout's shelves, ``agent/costs.py``);
* its dwell: its own ``service_s`` plus every stop's.

The node matrix folds the internal length into the arc that enters a job::

    D[i, j] = travel(end_i, start_j) + internal_j    (i != j),    D[i, i] = 0

so the route cost (8) of a robot, ``sum_k D[t_{k-1}, t_k]``, is its legs between jobs
plus the internal routes of its jobs, and the total distance (9) follows.  Every formula
that sums D along a route (insertion deltas, the GA's fitness (10), the improvement
step, the OR-Tools reference) is then right without a second formula; what is no longer
true once a job has stops is symmetry, D[i, j] != D[j, i], which only the moves that
reverse a stretch of jobs must know about (``polish.py``).  A robot's start node is a
point: end = start, internal 0.  Without stops D is the travel matrix between the
points themselves, computed by the same single call as before.

**Time: a job's internal route is driven loaded.**  The robot picks at ``at`` and carries
the goods to the last stop, so every leg inside a job is driven at the loaded speed
(Table 7: 1.0 m/s against 1.5 m/s empty; the twin does the same, ``sim2d/steering.py``).
The completion time (16) of a route is therefore its legs between jobs over ``speed``
plus its jobs' internal routes over ``speed_loaded`` plus the dwell::

    T = C(i, S) / v + sum_j internal_j * (1 / v_loaded - 1 / v) + sum_j dwell_j

with C(i, S) the route cost (8) above (legs and internal routes).  The middle term is a
constant per job, like its dwell, so planners carry it in the job's service time
(:func:`job_seconds`): every formula that adds ``length / speed + service`` (the bids (14)
under the makespan, (16)-(17), the improvement step, the plan's ``makespan_s``) is then
right, and the GA's order of one robot's list (by length) is unchanged, since a constant
per job does not depend on the order.  Distances (9) are untouched.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import overload

import numpy as np

CostFn = Callable[[np.ndarray], np.ndarray]  # points (k, 2) -> travel costs (k, k)


def job_route(at: Sequence[float], stops: Sequence[object] = ()) -> np.ndarray:
    """The points a job visits, in order: ``at`` then each stop's ``at``; shape (1 + k, 2)."""
    pts = [tuple(at), *(tuple(s.at) for s in stops)]  # type: ignore[attr-defined]
    return np.array(pts, dtype=np.float64).reshape(-1, 2)


def job_end(at: Sequence[float], stops: Sequence[object] = ()) -> tuple[float, float]:
    """Where a job leaves the robot: its last stop, or ``at`` for a point task."""
    x, y = stops[-1].at if stops else at  # type: ignore[attr-defined]
    return float(x), float(y)


def job_dwell(service_s: float, stops: Sequence[object] = ()) -> float:
    """All the dwell of a job: its own ``service_s`` and every stop's, seconds."""
    return float(service_s) + float(sum(s.service_s for s in stops))  # type: ignore[attr-defined]


def loaded_factor(speed: float, speed_loaded: float | None) -> float:
    """Seconds per metre a loaded leg takes beyond the same leg empty: 1 / v_loaded - 1 / v.

    ``speed_loaded`` None: Table 7's ratio, 2/3 of ``speed`` (the fleet file's default).
    """
    vl = default_loaded(speed, speed_loaded)
    return 1.0 / vl - 1.0 / float(speed)


def default_loaded(speed: float, speed_loaded: float | None) -> float:
    """The loaded speed: as given, else 2/3 of ``speed`` (Table 7: 1.0 against 1.5 m/s)."""
    return float(speed_loaded) if speed_loaded is not None else float(speed) * 2.0 / 3.0


@overload
def job_seconds(dwell_s: float, internal_m: float, factor: float) -> float: ...
@overload
def job_seconds(dwell_s: np.ndarray, internal_m: float | np.ndarray, factor: float) -> np.ndarray: ...
@overload
def job_seconds(dwell_s: float | np.ndarray, internal_m: np.ndarray, factor: float) -> np.ndarray: ...
def job_seconds(dwell_s: float | np.ndarray, internal_m: float | np.ndarray,
                factor: float) -> float | np.ndarray:
    """A job's service time for planning: its dwell plus its internal route's loaded surcharge.

    ``factor`` is :func:`loaded_factor` (s/m); see the module docstring for why the
    surcharge is carried with the dwell (it is constant per job).
    """
    return dwell_s + internal_m * factor


def node_matrix(cost: CostFn, routes: Sequence[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """The node matrix D (N, N) and the internal length per node (N,), for one route per node.

    ``routes[i]`` (k_i, 2) are the points node i visits (a robot's start, a point task:
    one row).  With no multi-point route this is exactly ``cost(points)``, the matrix
    planners always used.  Otherwise ``cost`` is called once on the distinct points (an
    order's pick points repeat across jobs: a warehouse has few of them).
    """
    n = len(routes)
    lens = np.array([len(r) for r in routes], dtype=np.intp)
    if n == 0 or (lens == 1).all():
        pts = np.vstack(routes) if n else np.zeros((0, 2))
        return cost(pts), np.zeros(n)
    allpts = np.vstack(routes)
    uniq, inv = np.unique(allpts, axis=0, return_inverse=True)
    inv = np.asarray(inv).reshape(-1)
    travel = np.asarray(cost(uniq), dtype=np.float64)
    first_at = np.concatenate(([0], np.cumsum(lens)[:-1]))
    last_at = first_at + lens - 1
    # consecutive points inside one route: every index but each route's last
    inner = np.ones(len(allpts), dtype=bool)
    inner[last_at] = False
    k = np.flatnonzero(inner)
    legs = travel[inv[k], inv[k + 1]]
    internal = np.zeros(n)
    np.add.at(internal, np.repeat(np.arange(n), lens - 1), legs)
    first, last = inv[first_at], inv[last_at]
    dist = travel[last[:, None], first[None, :]] + internal[None, :]
    np.fill_diagonal(dist, 0.0)  # no route goes from a node to itself
    return dist, internal


def is_symmetric(dist: np.ndarray, rtol: float = 1e-12) -> bool:
    """D equals its transpose up to rounding (point tasks: a metric, or paths around a layout).

    Not exact equality: a layout's shortest paths add the same legs in another order one
    way and the other (1e-14 apart on ``paper-warehouse``), and point tasks there must be
    planned as the symmetric problem they are.  A job with stops makes D asymmetric by
    its internal route, far beyond the tolerance.
    """
    if dist.size == 0:
        return True
    scale = float(np.abs(dist).max())
    return bool(np.allclose(dist, dist.T, rtol=0.0, atol=rtol * max(scale, 1e-300)))
