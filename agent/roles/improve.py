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

import numpy as np

from tendernet.agent.planning.capability import capable_one
from tendernet.agent.planning.distance import Metric, distance_matrix
from tendernet.agent.planning.jobs import job_dwell, job_route, node_matrix
from tendernet.agent.planning.objective import better as improves
from tendernet.agent.planning.objective import plan_key, route_times
from tendernet.agent.planning.polish import polish_routes
from tendernet.agent.planning.problem import problem_from_arrays
from tendernet.agent.planning.route import route_cost
from tendernet.protocol.messages import Capabilities, Contracts

Transfer = tuple[str, str, str]  # (job, from robot, to robot)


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
    is nothing safe to move.
    """
    robots = sorted(r for r in contracts if r in caps)
    if len(robots) < 2:
        return []
    # Completed contracts are history; an executing one stays where it is (it anchors its list).
    open_lists = {r: [h for h in contracts[r].contracts if not h.done] for r in robots}
    if any(h.order_id != order_id for r in robots for h in open_lists[r]):
        return []  # other orders' work: not ours to move
    jobs = [h.job for r in robots for h in open_lists[r]]
    if len(jobs) < 2:
        return []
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
    pending = [np.array(c, dtype=np.intp) for c in current]
    if objective == "makespan":
        speed = np.array([caps[r].speed for r in robots], dtype=np.float64)
        service = np.array([job_dwell(j.service_s, j.stops) for j in jobs], dtype=np.float64)
        offset = np.array([prob.dist[i, nodes[r][0]] / speed[i] + service[nodes[r][0] - n] if fixed[r] else 0.0
                           for i, r in enumerate(robots)])

        def key(routes: list[list[int]]) -> tuple[float, float]:
            lengths = np.array([route_cost(prob.dist, a, c) for a, c in zip(anchors, routes, strict=True)])
            dwell = np.array([service[np.array(c, dtype=np.intp) - n].sum() if c else 0.0 for c in routes])
            return plan_key(objective, route_times(lengths, speed, dwell, offset), lengths)

        # the planner's extended makespan budget (up to 1000 re-tenders on short lists) would
        # block the tenderer's loop for seconds while its own robot executes: the distance's
        # budget here, until the step runs off the loop (issue 10, part 3)
        budget = rounds if rounds is not None else int(min(400, 40 + 2 * len(jobs)))
        better = polish_routes(prob.dist, anchors, pending, mask, n, rng, retender_rounds=budget,
                               objective=objective, speed=speed, service=service, offset=offset,
                               internal=internal)
        if not improves(key(better), key(current), min_gain):
            return []
    else:
        before = committed + sum(route_cost(prob.dist, a, c) for a, c in zip(anchors, current, strict=True))
        better = polish_routes(prob.dist, anchors, pending, mask, n, rng, retender_rounds=rounds, internal=internal)
        after = committed + sum(route_cost(prob.dist, a, c) for a, c in zip(anchors, better, strict=True))
        if after > before * (1.0 - min_gain):
            return []
    holder = {node: robots[i] for i, c in enumerate(current) for node in c}  # movable jobs only
    job_of = {v: k for k, v in node_of.items()}
    return [(job_of[node], holder[node], robots[i]) for i, c in enumerate(better) for node in c
            if holder[node] != robots[i]]
