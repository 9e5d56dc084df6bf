"""The runtime's improvement step: contract transfers a tenderer proposes after its auction.

Once an order is allocated, its tenderer reads every live robot's list (their contracts
queryables), runs the same improvement step as the in-process planner
(:func:`agent.planning.polish.polish_routes`) and turns the result into transfers: job j
moves from robot a to robot b.  A transfer is an award to b and, once b confirms, a
cancel to a, so a job is never without a holder.  Only jobs of the tenderer's own order
move; a fleet whose robots hold other orders' jobs too is left as it is.
"""

from __future__ import annotations

import numpy as np

from agent.planning.distance import Metric
from agent.planning.polish import polish_routes
from agent.planning.problem import problem_from_arrays
from agent.planning.route import route_cost
from agent.roles.bidder import capable
from protocol.messages import Capabilities, Contracts

Transfer = tuple[str, str, str]  # (job, from robot, to robot)


def plan_transfers(order_id: str, caps: dict[str, Capabilities], contracts: dict[str, Contracts],
                   metric: Metric, rng: np.random.Generator, min_gain: float = 1e-3,
                   rounds: int | None = None) -> list[Transfer]:
    robots = sorted(r for r in contracts if r in caps)
    if len(robots) < 2:
        return []
    if any(h.order_id != order_id or h.done for r in robots for h in contracts[r].contracts):
        return []  # other orders' work, or work under way: not ours to move
    jobs = [h.job for r in robots for h in contracts[r].contracts]
    if len(jobs) < 2:
        return []
    n = len(robots)
    starts = np.array([caps[r].position for r in robots], dtype=np.float64)
    points = np.array([j.at for j in jobs], dtype=np.float64)
    mask = np.array([[capable(caps[r].capabilities, j) for j in jobs] for r in robots])
    prob = problem_from_arrays(starts, points, metric=metric, capable_mask=mask)
    node_of = {j.job_id: n + k for k, j in enumerate(jobs)}
    current = [[node_of[h.job.job_id] for h in contracts[r].contracts] for r in robots]
    before = sum(route_cost(prob.dist, i, c) for i, c in enumerate(current))
    better = polish_routes(prob.dist, list(range(n)), [np.array(c, dtype=np.intp) for c in current], mask, n,
                           rng, retender_rounds=rounds)
    after = sum(route_cost(prob.dist, i, c) for i, c in enumerate(better))
    if after > before * (1.0 - min_gain):
        return []
    holder = {node: robots[i] for i, c in enumerate(current) for node in c}
    job_of = {v: k for k, v in node_of.items()}
    return [(job_of[node], holder[node], robots[i]) for i, c in enumerate(better) for node in c
            if holder[node] != robots[i]]
