"""Jobs with stops: the node matrix, route cost (8), insertion, GA and polish on asymmetric costs.

Every optimum here is checked against brute force on tiny instances (<= 6 jobs, every
assignment and order), so a formula that forgets a job's internal route or prices a
reversed stretch as if costs were symmetric fails.
"""

from __future__ import annotations

import itertools
from functools import partial

import numpy as np
import pytest

from tendernet.agent import planner
from tendernet.agent.planning import polish
from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.ga import GAParams, order_tasks
from tendernet.agent.planning.jobs import is_symmetric, job_dwell, job_route, node_matrix
from tendernet.agent.planning.route import insertion_deltas, route_cost
from tendernet.protocol.instance import Instance, Robot, Task
from tendernet.protocol.types import Stop

COST = partial(distance_matrix, metric="euclidean")


def _stop_problem(rng: np.random.Generator, n: int, m: int, max_stops: int = 3):
    """n robots, m jobs with 0..max_stops stops each: (routes, D, internal)."""
    routes = [rng.random((1, 2)) * 10 for _ in range(n)]
    routes += [rng.random((1 + int(rng.integers(0, max_stops + 1)), 2)) * 10 for _ in range(m)]
    d, internal = node_matrix(COST, routes)
    return routes, d, internal


def _driven(routes: list[np.ndarray], start: int, order: list[int]) -> float:
    """What a robot really drives: point by point through every job's stops (no matrix)."""
    pts = np.vstack([routes[start][-1:], *[routes[j] for j in order]])
    return float(np.sqrt((np.diff(pts, axis=0) ** 2).sum(axis=1)).sum())


def _brute_force(d: np.ndarray, n: int, m: int, key) -> float:
    """The best key over every assignment of the m jobs to n robots and every order."""
    best = np.inf
    tasks = list(range(n, n + m))
    for perm in itertools.permutations(tasks):
        for cuts in itertools.combinations_with_replacement(range(m + 1), n - 1):
            bounds = (0, *cuts, m)
            routes = [list(perm[bounds[k]:bounds[k + 1]]) for k in range(n)]
            best = min(best, key(routes))
    return best


def test_node_matrix_folds_the_internal_route_into_the_arc_entering_a_job():
    routes = [np.array([[0.0, 0.0]]), np.array([[3.0, 0.0], [3.0, 4.0]]), np.array([[0.0, 4.0]])]
    d, internal = node_matrix(COST, routes)
    assert internal.tolist() == [0.0, 4.0, 0.0]
    assert d[0, 1] == pytest.approx(3.0 + 4.0)  # to its start, then its internal route
    assert d[1, 2] == pytest.approx(3.0)  # from its end (3, 4) to (0, 4)
    assert d[2, 1] == pytest.approx(5.0 + 4.0)  # (0, 4) -> (3, 0), then inside
    assert not is_symmetric(d)
    assert np.diag(d).tolist() == [0.0, 0.0, 0.0]


def test_point_tasks_give_exactly_the_old_matrix():
    pts = np.random.default_rng(3).random((9, 2)) * 10
    d, internal = node_matrix(COST, [pts[k : k + 1] for k in range(9)])
    assert np.array_equal(d, COST(pts)) and not internal.any()


def test_route_cost_is_legs_plus_internal_routes():
    rng = np.random.default_rng(0)
    routes, d, _ = _stop_problem(rng, 1, 5)
    for order in ([1, 2, 3, 4, 5], [5, 3, 1, 2, 4]):
        assert route_cost(d, 0, order) == pytest.approx(_driven(routes, 0, order))


def test_insertion_deltas_are_exact_on_asymmetric_costs():
    rng = np.random.default_rng(1)
    _, d, _ = _stop_problem(rng, 1, 6)
    assert not is_symmetric(d)
    order = np.array([1, 3, 5])
    tasks = np.array([2, 4, 6])
    deltas = insertion_deltas(d, 0, order, tasks)
    base = route_cost(d, 0, order)
    for ti, t in enumerate(tasks):
        for p in range(len(order) + 1):
            new = np.concatenate([order[:p], [t], order[p:]])
            assert deltas[ti, p] == pytest.approx(route_cost(d, 0, new) - base)


def _ext_routes(d, anchors, routes):
    ext = polish._extended(d)
    st = polish._Routes(anchors, routes, d.shape[0])
    return ext, st, polish._prefixes(ext, anchors, routes, d.shape[0])


@pytest.mark.parametrize("seed", range(4))
def test_two_opt_delta_prices_the_reversed_stretch_as_driven(seed):
    rng = np.random.default_rng(seed)
    _, d, _ = _stop_problem(rng, 1, 6)
    anchors, routes = [0], [[1, 2, 3, 4, 5, 6]]
    ext, st, pre = _ext_routes(d, anchors, routes)
    base = route_cost(ext, 0, routes[0])
    nodes = [0, *routes[0]]
    checked = 0
    for q in nodes:
        for y in nodes:
            if y in (q, st.succ[q], st.pred[q]):
                continue
            got = float(polish._two_opt_delta(ext, st, np.array(q), np.array(y), pre))
            after = [list(r) for r in routes]
            polish._apply(("two_opt", q, y), st, after)
            assert got == pytest.approx(route_cost(ext, 0, after[0]) - base), (q, y)
            checked += 1
    assert checked > 10


@pytest.mark.parametrize("seed", range(4))
def test_a_stretch_put_back_reversed_costs_what_it_costs_backwards(seed):
    rng = np.random.default_rng(seed)
    _, d, _ = _stop_problem(rng, 1, 6)
    anchors, routes = [0], [[1, 2, 3, 4, 5, 6]]
    ext, st, pre = _ext_routes(d, anchors, routes)
    u, w = 2, 4  # the stretch 2, 3, 4
    forward = ext[2, 3] + ext[3, 4]
    backward = ext[4, 3] + ext[3, 2]
    assert polish._reversal(pre, np.array(u), np.array(w)) == pytest.approx(backward - forward)
    # the relocate move of the descent: stretch (2, 3, 4) after node 6, reversed
    after = [list(r) for r in routes]
    polish._apply(("relocate", 2, 3, 6, True), st, after)
    assert after == [[1, 5, 6, 4, 3, 2]]
    rem = ext[1, 2] + ext[4, 5] - ext[1, 5]
    ins = ext[6, 4] + ext[2, d.shape[0]] - ext[6, d.shape[0]] + polish._reversal(pre, np.array(u), np.array(w))
    assert ins - rem == pytest.approx(route_cost(ext, 0, after[0]) - route_cost(ext, 0, routes[0]))


def _key_distance(d, n):
    return lambda routes: sum(route_cost(d, i, r) for i, r in enumerate(routes))


def _key_makespan(d, n, speed, service):
    def key(routes):
        times = [route_cost(d, i, r) / speed[i] + sum(service[t - n] for t in r) for i, r in enumerate(routes)]
        return max(times)
    return key


@pytest.mark.parametrize("seed", range(5))
def test_polish_distance_reaches_the_brute_force_optimum_on_stop_jobs(seed):
    rng = np.random.default_rng(100 + seed)
    n, m = 2, 6
    _, d, internal = _stop_problem(rng, n, m)
    assert not is_symmetric(d)
    tasks = rng.permutation(np.arange(n, n + m))
    pending = [tasks[:3], tasks[3:]]
    got = polish.polish_routes(d, [0, 1], pending, np.ones((n, m), bool), n, np.random.default_rng(seed),
                               internal=internal)
    assert sorted(t for r in got for t in r) == list(range(n, n + m))
    key = _key_distance(d, n)
    assert key(got) == pytest.approx(_brute_force(d, n, m, key))


@pytest.mark.parametrize("seed", range(5))
def test_polish_makespan_reaches_the_brute_force_optimum_on_stop_jobs(seed):
    rng = np.random.default_rng(200 + seed)
    n, m = 2, 6
    _, d, internal = _stop_problem(rng, n, m)
    speed = np.array([1.0, 1.5])
    service = rng.uniform(0, 5, m)
    tasks = rng.permutation(np.arange(n, n + m))
    pending = [tasks[:4], tasks[4:]]
    got = polish.polish_routes(d, [0, 1], pending, np.ones((n, m), bool), n, np.random.default_rng(seed),
                               objective="makespan", speed=speed, service=service, internal=internal)
    key = _key_makespan(d, n, speed, service)
    assert key(got) == pytest.approx(_brute_force(d, n, m, key))


@pytest.mark.parametrize("seed", range(4))
def test_ga_orders_stop_jobs_as_brute_force_does(seed):
    rng = np.random.default_rng(300 + seed)
    _, d, _ = _stop_problem(rng, 1, 6)
    genes = np.arange(1, 7)[None, :]
    # the GA is a heuristic: given generations enough (stagnation 30, not 10) it finds the optimum
    res = order_tasks(d, np.array([0]), genes, np.random.default_rng(seed), GAParams(generations=200, stagnation=30))
    best = min(route_cost(d, 0, list(p)) for p in itertools.permutations(range(1, 7)))
    assert res.costs[0] == pytest.approx(best)
    assert route_cost(d, 0, res.orders[0]) == pytest.approx(res.costs[0])


def _instance(objective: str = "makespan") -> Instance:
    robots = [Robot(id="R1", start=(0.0, 0.0), speed=0.5), Robot(id="R2", start=(10.0, 0.0), speed=1.0)]
    tasks = [
        Task(id="o1", at=(1.0, 1.0), service_s=2.0, stops=[Stop(at=(1.0, 5.0), service_s=3.0, pieces=2),
                                                           Stop(at=(5.0, 5.0), service_s=4.0)]),
        Task(id="o2", at=(9.0, 1.0), service_s=1.0, stops=[Stop(at=(9.0, 6.0), service_s=1.0)]),
        Task(id="p3", at=(5.0, 0.0), service_s=0.5),
        Task(id="o4", at=(2.0, 2.0), stops=[Stop(at=(8.0, 2.0), service_s=6.0)]),
    ]
    return Instance(name="stops", robots=robots, tasks=tasks, objective=objective)  # type: ignore[arg-type]


@pytest.mark.parametrize("objective", ["makespan", "distance"])
def test_plan_totals_count_internal_routes_and_every_stops_dwell(objective):
    inst = _instance(objective)
    plan, _, problem = planner.plan_instance(inst, "aga-cnp", seed=1)
    pts = {t.id: job_route(t.at, t.stops) for t in inst.tasks}
    dwell = {t.id: job_dwell(t.service_s, t.stops) for t in inst.tasks}
    assert dwell["o1"] == 9.0
    lengths, times = {}, {}
    for r in inst.robots:
        route = plan.routes[r.id]
        legs = np.vstack([np.array([r.start]), *[pts[j] for j in route]]) if route else np.zeros((1, 2))
        lengths[r.id] = float(np.sqrt((np.diff(legs, axis=0) ** 2).sum(axis=1)).sum())
        inside = sum(float(np.sqrt((np.diff(pts[j], axis=0) ** 2).sum(axis=1)).sum()) for j in route)
        # between jobs at speed, inside a job (carrying its goods) at the loaded speed: 2/3 of it
        times[r.id] = (lengths[r.id] - inside) / r.speed + inside / (r.speed * 2 / 3) + sum(dwell[j] for j in route)
    assert plan.total_distance == pytest.approx(sum(lengths.values()), abs=1e-5)
    assert plan.per_robot_distance == pytest.approx(lengths, abs=1e-5)
    assert plan.makespan_s == pytest.approx(max(times.values()), abs=1e-5)
    # and it is the best plan there is (4 jobs, 2 robots: every assignment and order)
    n = problem.n_robots
    if objective == "makespan":
        # the planner optimises with the fleet's mean loaded surcharge in each job's service
        # (exact for robots of one speed; these two differ), and reports each robot's own above
        key = _key_makespan(problem.dist, n, problem.speed, problem.service)
        nodes = [[n + [t.id for t in inst.tasks].index(j) for j in plan.routes[r.id]] for r in inst.robots]
        assert key(nodes) == pytest.approx(_brute_force(problem.dist, n, 4, key), abs=1e-5)
    else:
        key = _key_distance(problem.dist, n)
        assert plan.total_distance == pytest.approx(_brute_force(problem.dist, n, 4, key), abs=1e-5)


@pytest.mark.parametrize("method", ["auction", "cnp", "sga-cnp"])
def test_every_method_plans_stop_jobs(method):
    plan, _, _ = planner.plan_instance(_instance(), method, seed=1)
    assert sorted(j for r in plan.routes.values() for j in r) == ["o1", "o2", "o4", "p3"]
    assert plan.total_distance >= 4.0 + 5.0 + 6.0  # at least the internal routes


def test_a_layout_s_rounding_does_not_make_point_tasks_asymmetric():
    d = COST(np.random.default_rng(5).random((30, 2)) * 50)
    noisy = d + np.triu(np.full_like(d, 1e-14), 1)  # what paths around shelves differ by, one way and back
    assert is_symmetric(noisy) and not np.array_equal(noisy, noisy.T)
    _, stops, _ = _stop_problem(np.random.default_rng(5), 2, 4)
    assert not is_symmetric(stops)
