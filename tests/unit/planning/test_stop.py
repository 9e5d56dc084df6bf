"""Stop criteria of the GA (section 3.2.2, step 6) and the deadline a bidder prices under."""

import numpy as np
import pytest

from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.ga import GAParams, order_tasks
from tendernet.agent.planning.stop import Deadline, FirstOf, MaxGenerations, Stagnation


class FakeClock:
    """Advances one tick per reading: the GA reads it once per generation."""

    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        self.now += 1.0
        return self.now


def _lists(seed: int = 0, rows: int = 4, length: int = 9):
    pts = np.random.default_rng(seed).random((rows * (length + 1), 2)) * 10
    starts = np.arange(rows) * (length + 1)
    genes = starts[:, None] + 1 + np.arange(length)[None, :]
    return distance_matrix(pts), starts, genes


def test_deadline_with_a_fake_clock_stops_the_ga_after_n_generations():
    d, starts, genes = _lists()
    clock = FakeClock()
    # readings 1, 2, 3, ... before generations 1, 2, 3, ...: at = 6 allows five generations
    res = order_tasks(d, starts, genes, np.random.default_rng(0), GAParams(stagnation=1000),
                      stop=Deadline(at=6.0, clock=clock))
    assert res.generations == 5
    assert res.history.shape == (6, 4)
    assert clock.now == 6.0


def test_a_deadline_already_past_runs_no_generation():
    d, starts, genes = _lists()
    res = order_tasks(d, starts, genes, np.random.default_rng(0), GAParams(), stop=Deadline(0.0, lambda: 5.0))
    assert res.generations == 0
    for row in range(len(starts)):  # still a valid order of each list
        assert sorted(res.orders[row].tolist()) == sorted(genes[row].tolist())


def test_max_generations_alone_ignores_stagnation():
    d = distance_matrix(np.array([[0, 0], [1, 0], [2, 0], [3, 0]], dtype=float))
    # this list is solved at once, so the default stop (stagnation 10) quits early ...
    default = order_tasks(d, np.array([0]), np.array([[3, 1, 2]]), np.random.default_rng(0), GAParams())
    assert default.generations < 50
    # ... but MaxGenerations alone runs every generation
    res = order_tasks(d, np.array([0]), np.array([[3, 1, 2]]), np.random.default_rng(0), GAParams(),
                      stop=MaxGenerations(17))
    assert res.generations == 17


def test_the_default_stop_is_the_params_stop_bit_for_bit():
    d, starts, genes = _lists(3)
    params = GAParams(population=30, elite=15)
    a = order_tasks(d, starts, genes, np.random.default_rng(7), params)
    b = order_tasks(d, starts, genes, np.random.default_rng(7), params, stop=params.stop())
    c = order_tasks(d, starts, genes, np.random.default_rng(7), params,
                    stop=FirstOf(MaxGenerations(50), Stagnation(10), Deadline(float("inf"))))
    for other in (b, c):
        assert other.generations == a.generations
        assert (other.orders == a.orders).all() and (other.history == a.history).all()


def test_criteria_by_hand():
    stagnant = np.array([3, 12])
    assert MaxGenerations(5)(5, stagnant) and not MaxGenerations(5)(4, stagnant)
    assert not Stagnation(10)(1, stagnant)  # one list still improves
    assert Stagnation(3)(1, stagnant)
    assert FirstOf(MaxGenerations(100), Stagnation(3))(1, stagnant)
    assert not FirstOf(MaxGenerations(100), Stagnation(13))(1, stagnant)
    assert Deadline.after(2.0, clock=lambda: 10.0).at == 12.0


@pytest.mark.parametrize(("make", "message"), [
    (lambda: MaxGenerations(-1), r"generations < 0 not understood \(-1\)\."),
    (lambda: Stagnation(0), r"stagnation < 1 not understood \(0\)\."),
    (lambda: Deadline.after(-1.0), r"deadline budget < 0 not understood \(-1.0\)\."),
    (lambda: FirstOf(), r"FirstOf\(\) without criteria not understood\."),
])
def test_bad_criteria_name_themselves(make, message):
    with pytest.raises(ValueError, match=message):
        make()
