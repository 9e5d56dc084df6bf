"""The runtime's improvement step: contract transfers a tenderer proposes after its auction.

Once an order is allocated, its tenderer reads every live robot's list (their contracts
queryables), runs the same improvement step as the in-process planner
(:func:`tendernet.agent.planning.polish.polish_routes`) and turns the result into transfers: job j
moves from robot a to robot b.  A transfer is an award to b and, once b confirms, a
cancel to a, so a job is never without a holder.  Only jobs of the tenderer's own order
move; a fleet whose robots hold other orders' jobs too is left as it is.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from tendernet.agent.planning.capability import capable_one
from tendernet.agent.planning.distance import Metric, distance_matrix
from tendernet.agent.planning.jobs import job_dwell, job_route, job_seconds, loaded_factor, node_matrix
from tendernet.agent.planning.objective import better as improves
from tendernet.agent.planning.objective import plan_key, route_times
from tendernet.agent.planning.polish import polish_routes
from tendernet.agent.planning.problem import problem_from_arrays
from tendernet.agent.planning.route import route_cost
from tendernet.protocol.messages import Capabilities, Contracts

Transfer = tuple[str, str, str]  # (job, from robot, to robot)


@dataclass(frozen=True)
class TransferSearch:
    """What the improvement step searches, as plain arrays (picklable: the agent runs the
    search in a worker process, :mod:`tendernet.agent.runtime.improver`, off its loop).

    Node numbering is :func:`~tendernet.agent.planning.polish.polish_routes`': robots
    0..n-1, the open jobs n..; ``anchors`` are where each list's movable part starts (the
    robot, or its executing job), ``current`` the movable lists as they stand.
    """

    objective: str
    dist: np.ndarray
    anchors: list[int]
    current: list[list[int]]
    mask: np.ndarray
    n_robots: int
    robots: list[str]
    job_ids: list[str]  # node n + k is job_ids[k]
    committed: float  # the executing jobs' legs: part of the total, never moved
    min_gain: float
    rounds: int | None
    speed: np.ndarray | None = None
    service: np.ndarray | None = None
    offset: np.ndarray | None = None
    internal: np.ndarray | None = None  # jobs' internal route lengths folded into dist (planning.jobs)


def transfer_search(order_id: str, caps: dict[str, Capabilities], contracts: dict[str, Contracts],
                    metric: Metric, min_gain: float = 1e-3, rounds: int | None = None,
                    cost_fn: Callable[[np.ndarray], np.ndarray] | None = None,
                    objective: str = "distance") -> TransferSearch | None:
    """The search :func:`plan_transfers` runs, or None when there is nothing safe to move."""
    robots = sorted(r for r in contracts if r in caps)
    if len(robots) < 2:
        return None
    # Completed contracts are history; an executing one stays where it is (it anchors its list).
    open_lists = {r: [h for h in contracts[r].contracts if not h.done] for r in robots}
    if any(h.order_id != order_id for r in robots for h in open_lists[r]):
        return None  # other orders' work: not ours to move
    jobs = [h.job for r in robots for h in open_lists[r]]
    if len(jobs) < 2:
        return None
    n = len(robots)
    starts = np.array([caps[r].position for r in robots], dtype=np.float64)
    points = np.array([j.at for j in jobs], dtype=np.float64)
    mask = np.array([[capable_one(caps[r].capabilities, j.requires) for j in jobs] for r in robots])
    def costs(points: np.ndarray) -> np.ndarray:  # the same travel costs the bidders price with
        return distance_matrix(points, metric=metric) if cost_fn is None else cost_fn(points)

    # jobs with stops: entered at `at`, left from the last stop, internal route folded in (planning.jobs)
    dist, internal = node_matrix(costs, [starts[i : i + 1] for i in range(n)] + [job_route(j.at, j.stops)
                                                                                 for j in jobs])
    prob = problem_from_arrays(starts, points, metric=metric, capable_mask=mask, dist=dist, internal=internal)
    node_of = {j.job_id: n + k for k, j in enumerate(jobs)}
    nodes = {r: [node_of[h.job.job_id] for h in open_lists[r]] for r in robots}
    fixed = {r: 1 if contracts[r].executing and nodes[r] else 0 for r in robots}
    anchors = [nodes[r][0] if fixed[r] else i for i, r in enumerate(robots)]
    current = [nodes[r][fixed[r]:] for r in robots]
    committed = sum(float(prob.dist[i, nodes[r][0]]) for i, r in enumerate(robots) if fixed[r])
    search = TransferSearch(objective, prob.dist, anchors, current, mask, n, robots, [j.job_id for j in jobs],
                            committed, min_gain, rounds, internal=internal)
    if objective != "makespan":
        return search
    speed = np.array([caps[r].speed for r in robots], dtype=np.float64)
    # a job's internal route is driven loaded: its extra time rides with its dwell (planning.jobs);
    # one factor for the fleet, as in-process (exact when the robots' speeds agree)
    factor = float(np.mean([loaded_factor(caps[r].speed, caps[r].speed_loaded) for r in robots]))
    dwell = np.array([job_dwell(j.service_s, j.stops) for j in jobs], dtype=np.float64)
    service = np.asarray(job_seconds(dwell, internal[n:], factor), dtype=np.float64)
    offset = np.array([prob.dist[i, nodes[r][0]] / speed[i] + service[nodes[r][0] - n] if fixed[r] else 0.0
                       for i, r in enumerate(robots)])
    return replace(search, speed=speed, service=service, offset=offset)


def search_routes(s: TransferSearch, rng: np.random.Generator,
                  stop: Callable[[], bool] | None = None) -> list[list[int]]:
    """The improvement step's search proper (pure; seconds on hundreds of jobs): new movable lists.

    ``stop``: checked between re-tenders; when it holds, the best plan found so far is returned.
    """
    pending = [np.array(c, dtype=np.intp) for c in s.current]
    if s.objective == "makespan":
        # the planner's own budget of re-tenders (up to 1000 on short lists, where min-max
        # plateaus need them), bounded in time by ``stop`` (the agent's budget).  With the
        # distance's budget (88 re-tenders at 24 jobs) a fleet pricing by insertion ended
        # paper-fig10 at a makespan of 36.89 s where the optimum is 32.48
        return polish_routes(s.dist, s.anchors, pending, s.mask, s.n_robots, rng, retender_rounds=s.rounds,
                             objective=s.objective, speed=s.speed, service=s.service, offset=s.offset,
                             internal=s.internal, stop=stop)
    return polish_routes(s.dist, s.anchors, pending, s.mask, s.n_robots, rng, retender_rounds=s.rounds,
                         internal=s.internal, stop=stop)


def search_key(s: TransferSearch, routes: list[list[int]]) -> tuple[float, float]:
    """What the search compares plans by: (makespan s, total) or (total, 0); the open lists only."""
    n, dist = s.n_robots, s.dist
    lengths = np.array([route_cost(dist, a, c) for a, c in zip(s.anchors, routes, strict=True)])
    if s.objective != "makespan":
        return s.committed + float(lengths.sum()), 0.0
    assert s.speed is not None and s.service is not None and s.offset is not None
    service = s.service
    dwell = np.array([service[np.array(c, dtype=np.intp) - n].sum() if c else 0.0 for c in routes])
    return plan_key(s.objective, route_times(lengths, s.speed, dwell, s.offset), lengths)


def improves_on(s: TransferSearch, better: list[list[int]]) -> bool:
    """Whether ``better`` improves on ``s.current`` by more than ``s.min_gain`` (by moves, by order, or both)."""
    if s.objective == "makespan":
        return improves(search_key(s, better), search_key(s, s.current), s.min_gain)
    return search_key(s, better)[0] <= search_key(s, s.current)[0] * (1.0 - s.min_gain)


def transfers_of(s: TransferSearch, better: list[list[int]]) -> list[Transfer]:
    """The moves from ``s.current`` to ``better``, if it improves by more than ``s.min_gain``."""
    if not improves_on(s, better):
        return []
    holder = {node: s.robots[i] for i, c in enumerate(s.current) for node in c}  # movable jobs only
    return [(s.job_ids[node - s.n_robots], holder[node], s.robots[i]) for i, c in enumerate(better) for node in c
            if holder[node] != s.robots[i]]


def planned_lists(s: TransferSearch, routes: list[list[int]]) -> dict[str, list[str]]:
    """Each robot's open list in ``routes`` as job ids, in order (what a transfer tells its robots)."""
    return {robot: [s.job_ids[node - s.n_robots] for node in route]
            for robot, route in zip(s.robots, routes, strict=True)}


def plan_transfers(order_id: str, caps: dict[str, Capabilities], contracts: dict[str, Contracts],
                   metric: Metric, rng: np.random.Generator, min_gain: float = 1e-3,
                   rounds: int | None = None,
                   cost_fn: Callable[[np.ndarray], np.ndarray] | None = None,
                   objective: str = "distance") -> list[Transfer]:
    """Transfers (job, from, to) that improve the fleet's open lists of ``order_id`` by > ``min_gain``.

    ``objective`` "distance": the open lists' total length must fall by more than
    ``min_gain`` (relative); "makespan": their latest completion time (each robot's speed,
    the jobs' service times, the executing job's leg and dwell counted) must fall by more
    than ``min_gain``, or stay and the total length fall by more than it.  Travel costs
    come from ``cost_fn``, the bidders' own (the agent builds it with
    ``tendernet.agent.costs.travel_costs``); None = the fleet's metric.  Empty when there
    is nothing safe to move.  In one call: :func:`transfer_search`, :func:`search_routes`,
    :func:`transfers_of` (the agent runs the middle one off its loop).
    """
    s = transfer_search(order_id, caps, contracts, metric, min_gain, rounds, cost_fn, objective)
    if s is None:
        return []
    return transfers_of(s, search_routes(s, rng))
