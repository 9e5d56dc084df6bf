"""The makespan objective: completion times with service, ties by distance, an improvement
step that never raises the makespan and respects capability (4) and frozen tasks."""

from __future__ import annotations

import itertools

import msgspec
import numpy as np
import pytest

from tendernet.agent.catalog import random_instance
from tendernet.agent.planner import PlanOptions, plan_instance, problem_from_instance, route_lengths, route_times
from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.objective import better, check_objective, plan_key
from tendernet.agent.planning.polish import polish_routes
from tendernet.agent.planning.route import route_cost
from tendernet.protocol.instance import Instance, Robot, Task


def key(d, anchors, routes, speed, service, n, offset=None):
    offset = np.zeros(len(anchors)) if offset is None else offset
    lengths = np.array([route_cost(d, a, r) for a, r in zip(anchors, routes, strict=True)])
    dwell = np.array([service[np.array(r, dtype=np.intp) - n].sum() if len(r) else 0.0 for r in routes])
    return plan_key("makespan", offset + lengths / speed + dwell, lengths)


def test_plan_key_is_makespan_then_distance():
    times, lengths = np.array([3.0, 5.0]), np.array([2.0, 1.0])
    assert plan_key("makespan", times, lengths) == (5.0, 3.0)
    assert plan_key("distance", times, lengths) == (3.0, 0.0)
    assert better((4.0, 9.0), (5.0, 1.0))  # a lower makespan wins whatever the distance
    assert better((5.0, 2.0), (5.0, 3.0))  # equal makespan: the shorter total wins
    assert not better((5.0, 3.0), (5.0, 3.0))
    assert not better((5.0 + 1e-6, 1.0), (5.0, 3.0))
    with pytest.raises(ValueError, match="objective 'fastest' not understood"):
        check_objective("fastest")


def _instance(robots, tasks, **kw) -> Instance:
    return Instance(name="t", robots=robots, tasks=tasks, **kw)


def brute_force(problem) -> tuple[float, float]:
    """Best (makespan, total distance) over every assignment and order: tiny instances only."""
    n, m = problem.n_robots, problem.n_tasks
    best = (np.inf, np.inf)
    for owners in itertools.product(range(n), repeat=m):
        per = [[problem.node(j) for j in range(m) if owners[j] == r] for r in range(n)]
        if any(not problem.capable[r, j] for j, r in enumerate(owners)):
            continue
        for orders in itertools.product(*[list(itertools.permutations(p)) for p in per]):
            routes = [list(o) for o in orders]
            k = plan_key("makespan", route_times(problem, routes), route_lengths(problem, routes))
            best = min(best, k)
    return best


def test_completion_time_counts_speed_and_service():
    # one slow robot next to four tasks with a long dwell, one fast robot 4 m away: the
    # distance plan gives all to the near one; the makespan plan shares the dwell out
    robots = [Robot(id="slow", start=(0.0, 0.0), speed=0.5), Robot(id="fast", start=(4.0, 0.0), speed=2.0)]
    tasks = [Task(id=str(k), at=(0.0, float(k + 1)), service_s=10.0 + k) for k in range(4)]
    inst = _instance(robots, tasks)
    dist_plan = plan_instance(inst, "aga-cnp", 0, PlanOptions(objective="distance"))[0]
    ms_plan = plan_instance(inst, "aga-cnp", 0, PlanOptions(objective="makespan"))[0]
    assert dist_plan.routes["slow"] == ["0", "1", "2", "3"]
    assert dist_plan.makespan_s == pytest.approx(4 / 0.5 + 46.0)  # travel at its speed plus every dwell
    assert ms_plan.objective == "makespan" and dist_plan.objective == "distance"
    optimum = brute_force(problem_from_instance(inst))
    assert (ms_plan.makespan_s, ms_plan.total_distance) == pytest.approx(optimum, abs=1e-5)
    assert ms_plan.makespan_s < 0.6 * dist_plan.makespan_s


def test_ties_in_makespan_are_broken_by_total_distance():
    # robot 0 does the task with a 100 s dwell and sets the makespan whatever happens;
    # task 4 may go to robot 1 (0.5 m) or robot 2 (12.5 m) without changing it
    pts = np.array([[0, 0], [0, 5], [0, -8], [1, 0], [0, 4.5]], dtype=float)
    d = distance_matrix(pts)
    service = np.array([100.0, 0.0])
    speed = np.ones(3)
    start = [[3], [], [4]]
    routes = polish_routes(d, [0, 1, 2], [np.array(r) for r in start], np.ones((3, 2), bool), 3,
                           np.random.default_rng(0), objective="makespan", speed=speed, service=service)
    assert routes == [[3], [4], []]
    before, after = key(d, [0, 1, 2], start, speed, service, 3), key(d, [0, 1, 2], routes, speed, service, 3)
    assert after[0] == before[0] and after[1] < before[1]


@pytest.mark.parametrize("trial", range(6))
def test_the_makespan_polish_never_raises_the_makespan_and_keeps_every_task(trial):
    rng = np.random.default_rng(100 + trial)
    n, m = 3 + trial % 3, 18 + 4 * trial
    d = distance_matrix(rng.random((n + m, 2)) * 20)
    speed = rng.choice([0.5, 1.0, 2.0], n)
    service = rng.choice([0.0, 1.0, 5.0], m)
    cap = rng.random((n, m)) < 0.7
    cap[0] = True  # every task has a capable robot
    owner = [rng.choice(np.flatnonzero(cap[:, j])) for j in range(m)]
    start = [[n + j for j in range(m) if owner[j] == r] for r in range(n)]
    before = key(d, list(range(n)), start, speed, service, n)
    routes = polish_routes(d, list(range(n)), [np.array(r, dtype=np.intp) for r in start], cap, n,
                           np.random.default_rng(trial), objective="makespan", speed=speed, service=service)
    after = key(d, list(range(n)), routes, speed, service, n)
    assert sorted(t for r in routes for t in r) == list(range(n, n + m))
    assert after[0] <= before[0] + 1e-9
    assert all(cap[r, t - n] for r, route in enumerate(routes) for t in route)  # capability (4)
    # from a good plan too: a second pass with another seed never gives back a worse one
    again = polish_routes(d, list(range(n)), [np.array(r, dtype=np.intp) for r in routes], cap, n,
                          np.random.default_rng(trial + 50), objective="makespan", speed=speed, service=service)
    assert not better(after, key(d, list(range(n)), again, speed, service, n), 0.0)


def test_the_makespan_polish_leaves_executing_tasks_and_counts_their_time():
    # anchors 2 and 3 are executing tasks; robot 0 has 50 s committed before its list
    rng = np.random.default_rng(3)
    d = distance_matrix(rng.random((14, 2)) * 10)
    cap = np.ones((2, 12), dtype=bool)
    offset = np.array([50.0, 0.0])
    start = [[4, 5, 6, 7], [8, 9, 10, 11, 12, 13]]
    routes = polish_routes(d, [2, 3], [np.array(r) for r in start], cap, 2, np.random.default_rng(0),
                           objective="makespan", offset=offset)
    flat = [t for r in routes for t in r]
    assert 2 not in flat and 3 not in flat and sorted(flat) == list(range(4, 14))
    assert len(routes[0]) < len(start[0])  # the robot that is busy for 50 s gives work away
    assert key(d, [2, 3], routes, np.ones(2), np.zeros(14), 0, offset)[0] <= \
        key(d, [2, 3], start, np.ones(2), np.zeros(14), 0, offset)[0]


def test_completed_waves_stay_first_under_the_makespan():
    inst = random_instance(3, 18, 4, "euclidean")
    tasks = [msgspec.structs.replace(t, wave=0 if k < 9 else 1, service_s=float(k % 3))
             for k, t in enumerate(inst.tasks)]
    inst = msgspec.structs.replace(inst, tasks=tasks, waves_after="completed")
    _, alloc, _ = plan_instance(inst, "aga-cnp", 0, PlanOptions(objective="makespan"))
    first = alloc.waves[0]
    for before, after in zip(first, alloc.routes, strict=True):
        assert after[: len(before)] == before  # wave 0 was executed: it stays where it was


def test_the_makespan_plan_finishes_sooner_than_the_distance_plan():
    inst = random_instance(4, 40, 9, "manhattan")
    problem = problem_from_instance(inst)
    ms = plan_instance(inst, "aga-cnp", 1, PlanOptions(objective="makespan"))[1]
    dist = plan_instance(inst, "aga-cnp", 1, PlanOptions(objective="distance"))[1]
    assert route_times(problem, ms.routes).max() < 0.8 * route_times(problem, dist.routes).max()
    assert route_lengths(problem, dist.routes).sum() <= route_lengths(problem, ms.routes).sum()


@pytest.mark.parametrize("objective", ["makespan", "distance"])
def test_fig10_is_optimal_for_either_objective(fig10, objective):
    plan = plan_instance(fig10, "aga-cnp", 0, PlanOptions(objective=objective))[0]
    assert plan.total_distance == pytest.approx(46.197804, abs=1e-6)
    assert plan.makespan == pytest.approx(16.238108, abs=1e-6)
    assert plan.objective == objective
    assert plan.distance_variance == pytest.approx(float(np.var(list(plan.per_robot_distance.values()))), abs=1e-6)
