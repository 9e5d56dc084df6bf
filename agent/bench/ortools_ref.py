"""Reference solutions from OR-Tools routing, for the quality gap in ``tendernet bench``.

Open paths from each robot's start (a free dummy end node), capability (4) as allowed
vehicles per task, guided local search for a fixed time.  ``objective="distance"``
minimises the total distance (9); ``"makespan"`` adds a time dimension (travel at each
robot's own speed plus each task's service time) with a global span cost that dominates
the arc costs, so the latest completion time is minimised and the distance breaks ties.
OR-Tools is optional (``pip install -e .[bench]``); :func:`available` says whether it is.

Jobs with stops are modelled, not skipped: the problem's matrix already folds each job's
internal route into the arcs that enter it and its ``service`` is all of the job's dwell
(``planning/jobs.py``), and OR-Tools takes asymmetric arc costs as they are, so the
reference solves the same problem the planner does.
"""

from __future__ import annotations

import numpy as np

from tendernet.agent.planning.problem import Problem

_SCALE = 1000.0
_SPAN_WEIGHT = 100  # per time unit (ms) of makespan, against 1 per mm of distance


def available() -> bool:
    try:
        import ortools.constraint_solver.pywrapcp  # noqa: F401
    except ImportError:
        return False
    return True


def solve(problem: Problem, time_limit_s: float = 5.0, objective: str = "distance") -> list[list[int]] | None:
    """Routes (node ids per robot) minimising ``objective``, or None if no solution."""
    from ortools.constraint_solver import pywrapcp, routing_enums_pb2

    n, m = problem.n_robots, problem.n_tasks
    size = n + m + 1  # robots' starts, tasks, one shared free end
    end = n + m
    cost = np.zeros((size, size), dtype=np.int64)
    cost[: n + m, : n + m] = np.rint(problem.dist * _SCALE).astype(np.int64)
    cost[:, end] = 0
    cost[end, :] = 0
    manager = pywrapcp.RoutingIndexManager(size, n, list(range(n)), [end] * n)
    routing = pywrapcp.RoutingModel(manager)
    table = cost.tolist()

    def arc(i: int, j: int) -> int:
        return table[manager.IndexToNode(i)][manager.IndexToNode(j)]

    cb = routing.RegisterTransitCallback(arc)
    routing.SetArcCostEvaluatorOfAllVehicles(cb)
    if objective == "makespan":
        # time in ms: leg / speed of the vehicle, plus the service at the node left
        svc = np.zeros(size)
        svc[n : n + m] = problem.service
        dist = np.zeros((size, size))
        dist[: n + m, : n + m] = problem.dist
        dist[:, end] = 0.0
        dist[end, :] = 0.0
        transits = []
        for r in range(n):
            own = svc.copy()  # service carries the fleet's mean loaded surcharge: this robot's own (jobs.py)
            if problem.loaded is not None and problem.internal is not None:
                own[n : n + m] += problem.internal[n:] * (problem.loaded[r] - problem.loaded.mean())
            t = np.rint((dist / problem.speed[r] + own[:, None]) * _SCALE).astype(np.int64)
            t[:, end] = np.rint(own * _SCALE).astype(np.int64)  # the last task's dwell counts
            t_table = t.tolist()

            def transit(i: int, j: int, t_table=t_table) -> int:
                return t_table[manager.IndexToNode(i)][manager.IndexToNode(j)]

            transits.append(routing.RegisterTransitCallback(transit))
        horizon = int(np.rint((dist.sum() / problem.speed.min() + svc.sum()) * _SCALE)) + 1
        routing.AddDimensionWithVehicleTransits(transits, 0, horizon, True, "time")
        routing.GetDimensionOrDie("time").SetGlobalSpanCostCoefficient(_SPAN_WEIGHT)
    for j in range(m):
        allowed = [int(r) for r in np.flatnonzero(problem.capable[:, j])]
        idx = manager.NodeToIndex(n + j)
        if not allowed:
            routing.AddDisjunction([idx], 0)  # nobody can: leave it out at no cost
        elif len(allowed) < n:
            routing.VehicleVar(idx).SetValues(allowed)
    params = pywrapcp.DefaultRoutingSearchParameters()
    # for the makespan, a first solution over all vehicles at once: from PATH_CHEAPEST_ARC's
    # (everything on a few vehicles) guided local search does not recover in seconds
    # (10 x 100: makespan 96.9 vs 28.0 with parallel cheapest insertion, 5 s each)
    first = routing_enums_pb2.FirstSolutionStrategy
    params.first_solution_strategy = first.PARALLEL_CHEAPEST_INSERTION if objective == "makespan" \
        else first.PATH_CHEAPEST_ARC
    params.local_search_metaheuristic = routing_enums_pb2.LocalSearchMetaheuristic.GUIDED_LOCAL_SEARCH
    params.time_limit.FromMilliseconds(int(time_limit_s * 1000))
    sol = routing.SolveWithParameters(params)
    if sol is None:
        return None
    routes = []
    for r in range(n):
        idx, route = routing.Start(r), []
        idx = sol.Value(routing.NextVar(idx))
        while not routing.IsEnd(idx):
            route.append(manager.IndexToNode(idx))
            idx = sol.Value(routing.NextVar(idx))
        routes.append(route)
    return routes
