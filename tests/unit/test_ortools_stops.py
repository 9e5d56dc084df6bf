"""The OR-Tools reference of `tendernet bench` models jobs with stops (asymmetric costs)."""

from __future__ import annotations

import itertools

import pytest

from tendernet.agent.bench import ortools_ref
from tendernet.agent.planner import problem_from_instance, route_lengths, route_times
from tendernet.protocol.instance import Instance, Robot, Task
from tendernet.protocol.types import Stop

pytestmark = pytest.mark.skipif(not ortools_ref.available(), reason="OR-Tools not installed")


def _instance() -> Instance:
    robots = [Robot(id="A", start=(0.0, 0.0)), Robot(id="B", start=(10.0, 0.0), speed=2.0)]
    tasks = [Task(id="t0", at=(0.0, 1.0), service_s=3.0, stops=[Stop(at=(10.0, 1.0), service_s=1.0)]),
             Task(id="t1", at=(10.0, 2.0), stops=[Stop(at=(0.0, 2.0))]),
             Task(id="t2", at=(0.0, 3.0), service_s=2.0),
             Task(id="t3", at=(5.0, 5.0), stops=[Stop(at=(5.0, 9.0), service_s=4.0), Stop(at=(9.0, 9.0))])]
    return Instance(name="stops", robots=robots, tasks=tasks)


def _all_plans(problem):
    n, m = problem.n_robots, problem.n_tasks
    for perm in itertools.permutations(range(n, n + m)):
        for cut in range(m + 1):
            yield [list(perm[:cut]), list(perm[cut:])]


@pytest.mark.parametrize("objective", ["distance", "makespan"])
def test_ortools_finds_the_brute_force_optimum_of_a_stop_instance(objective):
    problem = problem_from_instance(_instance())
    routes = ortools_ref.solve(problem, time_limit_s=1.0, objective=objective)
    assert routes is not None
    if objective == "distance":
        best = min(route_lengths(problem, r).sum() for r in _all_plans(problem))
        assert route_lengths(problem, routes).sum() == pytest.approx(best, abs=1e-2)
    else:
        best = min(route_times(problem, r).max() for r in _all_plans(problem))
        assert route_times(problem, routes).max() == pytest.approx(best, abs=1e-2)
