import numpy as np

from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.polish import polish_routes
from tendernet.agent.planning.route import route_cost


def _total(d, anchors, routes):
    return sum(route_cost(d, a, r) for a, r in zip(anchors, routes, strict=True))


def test_polish_never_worsens_and_keeps_every_task(rng):
    for trial in range(5):
        n, m = 3, 30
        d = distance_matrix(rng.random((n + m, 2)) * 20)
        tasks = rng.permutation(np.arange(n, n + m))
        pending = [tasks[:10], tasks[10:20], tasks[20:]]
        cap = np.ones((n, m), dtype=bool)
        before = _total(d, [0, 1, 2], pending)
        after_routes = polish_routes(d, [0, 1, 2], pending, cap, n, np.random.default_rng(trial))
        assert sorted(t for r in after_routes for t in r) == sorted(tasks.tolist())
        assert _total(d, [0, 1, 2], after_routes) <= before + 1e-9


def test_polish_respects_capability(rng):
    n, m = 2, 20
    d = distance_matrix(rng.random((n + m, 2)) * 20)
    cap = np.ones((n, m), dtype=bool)
    cap[1, :10] = False  # robot 1 cannot do tasks 0-9
    pending = [np.arange(n, n + 10), np.arange(n + 10, n + m)]
    routes = polish_routes(d, [0, 1], pending, cap, n, np.random.default_rng(0))
    assert all(t >= n + 10 for t in routes[1])


def test_polish_keeps_anchors_out_of_the_lists(rng):
    # anchors are executing tasks (nodes 2 and 3) that must never be moved
    d = distance_matrix(rng.random((12, 2)) * 10)
    cap = np.ones((2, 10), dtype=bool)
    routes = polish_routes(d, [2, 3], [np.array([4, 5, 6, 7]), np.array([8, 9, 10, 11])], cap, 2,
                           np.random.default_rng(0))
    flat = [t for r in routes for t in r]
    assert 2 not in flat and 3 not in flat and sorted(flat) == list(range(4, 12))


def test_polish_finds_the_obvious_exchange():
    # robot 0 at x=0 holds the far task at x=10; robot 1 at x=10 holds the one at x=0
    pts = np.array([[0, 0], [10, 0], [10.5, 0], [0.5, 0]], dtype=float)
    d = distance_matrix(pts)
    routes = polish_routes(d, [0, 1], [np.array([2]), np.array([3])], np.ones((2, 2), bool), 2,
                           np.random.default_rng(0))
    assert routes == [[3], [2]]
