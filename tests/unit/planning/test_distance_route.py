import itertools

import numpy as np
import pytest

from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.route import (
    cheapest_insertion,
    completion_time,
    insert_at,
    insertion_deltas,
    route_cost,
)


def test_metrics_hand_computed():
    a = np.array([[0.0, 0.0], [3.0, 4.0]])
    assert distance_matrix(a, metric="euclidean")[0, 1] == pytest.approx(5.0)
    assert distance_matrix(a, metric="manhattan")[0, 1] == pytest.approx(7.0)  # formula (5)
    assert np.allclose(np.diag(distance_matrix(a)), 0.0)


def test_unknown_metric_is_rejected():
    with pytest.raises(ValueError, match="unknown metric"):
        distance_matrix(np.zeros((2, 2)), metric="chebyshev")  # type: ignore[arg-type]


def test_route_cost_is_open_path_formula_8():
    # robot at node 0 (0,0); tasks at (1,0), (1,1), (0,1): 1 + 1 + 1, no return leg
    d = distance_matrix(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=float))
    assert route_cost(d, 0, [1, 2, 3]) == pytest.approx(3.0)
    assert route_cost(d, 0, [3, 1]) == pytest.approx(1.0 + np.sqrt(2))
    assert route_cost(d, 0, []) == 0.0


def test_insertion_deltas_match_brute_force(rng):
    pts = rng.random((9, 2)) * 10
    d = distance_matrix(pts)
    order = np.array([1, 2, 3, 4])
    tasks = np.array([5, 6, 7, 8])
    deltas = insertion_deltas(d, 0, order, tasks)
    base = route_cost(d, 0, order)
    for ti, t in enumerate(tasks):
        for p in range(len(order) + 1):
            assert deltas[ti, p] == pytest.approx(route_cost(d, 0, insert_at(order, p, t)) - base)
    pos, best = cheapest_insertion(d, 0, order, tasks)
    assert best == pytest.approx(deltas.min(axis=1))
    assert all(deltas[i, pos[i]] == deltas[i].min() for i in range(len(tasks)))


def test_insertion_into_empty_list_is_the_distance_from_start(rng):
    d = distance_matrix(rng.random((4, 2)))
    deltas = insertion_deltas(d, 0, np.zeros(0, dtype=int), np.array([1, 2, 3]))
    assert deltas.shape == (3, 1)
    assert deltas[:, 0] == pytest.approx(d[0, 1:])


def test_route_cost_equals_the_sum_of_legs_for_every_order(rng):
    pts = rng.random((5, 2))
    d = distance_matrix(pts)
    for perm in itertools.permutations([1, 2, 3, 4]):
        path = pts[[0, *perm]]
        legs = np.sqrt((np.diff(path, axis=0) ** 2).sum(axis=1)).sum()
        assert route_cost(d, 0, perm) == pytest.approx(legs)


def test_completion_time_is_distance_over_speed_plus_dwell():
    # 12 m at 2 m/s plus 3 s of arm dwell; with unit speed and no dwell it is the distance (16)
    assert completion_time(12.0, 2.0, 3.0) == pytest.approx(9.0)
    assert completion_time(7.5, 1.0, 0.0) == pytest.approx(7.5)
    times = completion_time(np.array([4.0, 9.0]), np.array([2.0, 3.0]), np.array([1.0, 0.5]))
    assert times == pytest.approx([3.0, 3.5])


def test_insert_each_is_insert_at_row_by_row():
    import numpy as np

    from tendernet.agent.planning.route import insert_at, insert_each

    rng = np.random.default_rng(3)
    for size in (0, 1, 2, 7):
        order = rng.permutation(np.arange(10, 10 + size))
        pos = rng.integers(0, size + 1, 25)
        tasks = rng.integers(100, 200, 25)
        rows = insert_each(order, pos, tasks)
        assert rows.shape == (25, size + 1)
        for r in range(25):
            assert rows[r].tolist() == insert_at(order, int(pos[r]), int(tasks[r])).tolist()


@pytest.mark.parametrize("metric", ["euclidean", "manhattan"])
def test_distance_matrix_is_bit_identical_to_the_sum_over_coordinates(metric):
    """The per-coordinate arrays (5x faster) give the very sums the (k, l, 2) form gave:
    plans and the reproduced totals (46.198) do not move by a bit."""
    rng = np.random.default_rng(11)
    a, b = rng.uniform(-50, 50, (57, 2)), rng.uniform(-50, 50, (31, 2))
    diff = a[:, None, :] - b[None, :, :]
    reference = np.abs(diff).sum(axis=-1) if metric == "manhattan" else np.sqrt((diff * diff).sum(axis=-1))
    assert np.array_equal(distance_matrix(a, b, metric=metric), reference)
    assert distance_matrix(a, metric=metric).shape == (57, 57)
