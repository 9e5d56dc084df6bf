import itertools
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.ga import (
    GAParams,
    _adaptive_rate,
    _fitness,
    _roulette,
    invert_segment,
    move_gene,
    mutate,
    order_crossover,
    order_tasks,
)
from tendernet.agent.planning.route import route_cost


def _perms(seed: int, rows: int, length: int) -> np.ndarray:
    return np.argsort(np.random.default_rng(seed).random((rows, length)), axis=1)


@given(st.integers(0, 2**32 - 1), st.integers(1, 14))
def test_operators_keep_permutations(seed, length):
    rng = np.random.default_rng(seed)
    a, b = _perms(seed, 64, length), _perms(seed + 1, 64, length)
    for child in (order_crossover(a, b, rng), invert_segment(a, rng), move_gene(a, rng), mutate(a, rng)):
        assert (np.sort(child, axis=1) == np.arange(length)).all()


def _ox_reference(a, b, i, j):
    child = [None] * len(a)
    child[i:j] = a[i:j]
    fill = iter(g for g in b if g not in set(a[i:j]))
    return [g if g is not None else next(fill) for g in child]


def test_order_crossover_matches_the_textbook_definition():
    rng = np.random.default_rng(3)
    a, b = _perms(5, 200, 8), _perms(6, 200, 8)
    state = rng.bit_generator.state
    child = order_crossover(a, b, rng)
    rng.bit_generator.state = state  # replay the cut points
    x, y = rng.integers(0, 8, 200), rng.integers(0, 8, 200)
    for r in range(200):
        i, j = min(x[r], y[r]), max(x[r], y[r]) + 1
        assert child[r].tolist() == _ox_reference(a[r].tolist(), b[r].tolist(), i, j)


def test_adaptive_rates_formula_12():
    f = np.array([[1.0, 2.0, 3.0]])
    fmin, fmax = np.array([[1.0]]), np.array([[3.0]])
    rate = _adaptive_rate(f, fmin, fmax, k_mid=0.8, k_min=0.9, k_max=0.1, sine="printed")
    assert rate[0, 0] == pytest.approx(0.9)  # f = f_min -> k2
    assert rate[0, 2] == pytest.approx(0.1)  # f = f_max -> k3
    assert rate[0, 1] == pytest.approx(0.8 * math.sin(0.5))  # x = (3 - 2) / (3 - 1)
    half = _adaptive_rate(f, fmin, fmax, 0.8, 0.9, 0.1, sine="half-pi")
    assert half[0, 1] == pytest.approx(0.8 * math.sin(math.pi / 4))


def test_fitness_formula_10_is_reciprocal_extra_distance():
    cost = np.array([[12.0, 11.0, 10.0]])
    f = _fitness(cost, base=np.array([10.0]), eps=np.array([1e-3]))
    assert f[0] == pytest.approx([1 / 2.001, 1 / 1.001, 1 / 0.001])


def test_roulette_follows_formula_11():
    fit = np.array([[1.0, 3.0, 0.0, 6.0]])
    draws = _roulette(fit, 40_000, np.random.default_rng(0))[0]
    freq = np.bincount(draws, minlength=4) / draws.size
    assert freq == pytest.approx([0.1, 0.3, 0.0, 0.6], abs=0.01)


def test_ga_finds_the_optimum_of_small_lists():
    rng = np.random.default_rng(7)
    hits = 0
    for trial in range(10):
        pts = rng.random((8, 2)) * 10
        d = distance_matrix(pts)
        genes = np.arange(1, 8)
        best = min(route_cost(d, 0, p) for p in itertools.permutations(genes))
        res = order_tasks(d, np.array([0]), genes[None, :], np.random.default_rng(trial), GAParams())
        assert res.costs[0] == pytest.approx(route_cost(d, 0, res.orders[0]))
        assert sorted(res.orders[0].tolist()) == genes.tolist()
        hits += res.costs[0] <= best + 1e-9
    assert hits >= 8


def test_ga_is_deterministic_for_a_seed_and_batches_independently():
    rng = np.random.default_rng(1)
    d = distance_matrix(rng.random((13, 2)) * 10)
    genes = np.stack([np.arange(1, 7), np.arange(7, 13)])
    a = order_tasks(d, np.array([0, 0]), genes, np.random.default_rng(5))
    b = order_tasks(d, np.array([0, 0]), genes, np.random.default_rng(5))
    assert (a.orders == b.orders).all()
    assert set(a.orders[0].tolist()) == set(range(1, 7))
    assert set(a.orders[1].tolist()) == set(range(7, 13))


def test_stagnation_stops_early_and_history_never_worsens():
    d = distance_matrix(np.array([[0, 0], [1, 0], [2, 0], [3, 0]], dtype=float))
    res = order_tasks(d, np.array([0]), np.array([[3, 1, 2]]), np.random.default_rng(0),
                      GAParams(generations=50, stagnation=10))
    assert res.costs[0] == pytest.approx(3.0)
    assert res.generations < 50
    assert (np.diff(res.history[:, 0]) <= 1e-12).all()  # elitism


def test_aga_beats_sga_on_random_lists():
    """The adaptive GA's reason to exist (Fig. 7): lower cost than the SGA at small populations."""
    rng = np.random.default_rng(0)
    pts = rng.random((30, 11, 2)) * 10
    d = distance_matrix(pts.reshape(-1, 2))
    starts = np.arange(30) * 11
    genes = starts[:, None] + 1 + np.arange(10)[None, :]
    totals = {}
    for name, params in (("aga", GAParams.aga(seed_incumbent=False)), ("sga", GAParams.sga(seed_incumbent=False))):
        params = params.with_population(20)
        totals[name] = np.mean([order_tasks(d, starts, genes, np.random.default_rng(s), params).costs.sum()
                                for s in range(3)])
    assert totals["aga"] < totals["sga"]


@pytest.mark.parametrize(("bad", "message"), [
    (dict(population=1), r"population < 2 not understood \(1\)\."),
    (dict(elite=100), r"elite outside \[0, population = 100\) not understood \(100\)\."),
    (dict(generations=-1), r"generations < 0 not understood \(-1\)\."),
    (dict(stagnation=0), r"stagnation < 1 not understood \(0\)\."),
    (dict(k1=1.5), r"k1 outside \[0, 1\] not understood \(1.5\)\."),
    (dict(temperature=0), r"temperature <= 0 not understood \(0\)\."),
    (dict(cooling=1.5), r"cooling outside \(0, 1\] not understood \(1.5\)\."),
])
def test_bad_parameters_name_themselves(bad, message):
    with pytest.raises(ValueError, match=message):
        GAParams(**bad)
