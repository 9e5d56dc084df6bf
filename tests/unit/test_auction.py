import numpy as np
import pytest
from tendernet.agent.planning.auction import (
    AuctionParams,
    BidPool,
    bid_value,
    makespan_increment,
    price_pool,
    score,
    score_bids,
)
from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.ga import GAParams
from tendernet.agent.planning.route import route_cost


def test_bid_formula_14_hand_computed():
    p = AuctionParams()  # alpha = beta = gamma = 0.5
    # C(S+t) = 12, C(S) = 10, n = 4, CrV* = 0.5:
    # [0.5 * 12 / 4 + 0.5 * 2] * (1 - 0.5 * 0.5) = (1.5 + 1.0) * 0.75 = 1.875
    assert bid_value(12.0, 10.0, 4, 0.5, p) == pytest.approx(1.875)
    extra_only = AuctionParams(credit_applies_to="extra")
    assert bid_value(12.0, 10.0, 4, 0.5, extra_only) == pytest.approx(1.5 + 1.0 * 0.75)


def test_makespan_increment_16_and_score_17():
    assert makespan_increment(np.array([9.0, 12.0]), 10.0) == pytest.approx([0.0, 2.0])
    p = AuctionParams(score_weight=0.5)
    assert score(2.0, 4.0, p) == pytest.approx(3.0)
    # bidder 0 bids lower but would stretch the fleet's makespan; bidder 1 wins
    s = score_bids(np.array([1.0, 1.5]), np.array([14.0, 9.0]), 10.0, p)
    assert s == pytest.approx([2.5, 0.75])
    assert int(np.argmin(s)) == 1


def test_bid_pool_min_and_drop_formula_15():
    pool = BidPool(np.array([5, 6, 7]), np.array([3.0, 1.0, 2.0]), np.zeros(3), np.zeros((3, 1), int))
    assert pool.best() == 1
    pool.drop(6)
    assert pool.tasks.tolist() == [5, 7]
    assert pool.best() == 1  # task 7 now
    pool.drop(5)
    pool.drop(7)
    assert pool.best() is None


def test_price_pool_orders_include_the_task_and_keep_the_anchor_first(rng):
    pts = rng.random((12, 2)) * 10
    d = distance_matrix(pts)
    anchor, pending = 1, np.array([2, 3, 4, 5])  # node 1 = the executing task
    tasks = np.array([6, 7, 8, 9, 10, 11])
    committed = float(d[0, 1])
    pool = price_pool(d, anchor, committed, pending, 5, tasks, np.full(6, 0.5), rng,
                      GAParams(population=30, elite=15, generations=20), AuctionParams())
    old = committed + route_cost(d, anchor, pending)
    for k, t in enumerate(pool.tasks):
        order = pool.orders[k]
        assert sorted(order.tolist()) == sorted([*pending.tolist(), int(t)])
        assert pool.new_costs[k] == pytest.approx(committed + route_cost(d, anchor, order))
        assert pool.bids[k] == pytest.approx(bid_value(pool.new_costs[k], old, 6, 0.5, AuctionParams()))


def test_price_pool_with_top_k_still_prices_every_task(rng):
    d = distance_matrix(rng.random((10, 2)) * 10)
    pool = price_pool(d, 0, 0.0, np.array([1, 2, 3]), 3, np.arange(4, 10), np.zeros(6), rng,
                      GAParams(population=20, elite=10, generations=10), AuctionParams(price_top_k=2))
    assert pool.tasks.size == 6 and np.isfinite(pool.bids).all()


def test_bad_auction_weights_are_rejected():
    with pytest.raises(ValueError, match="score_weight"):
        AuctionParams(score_weight=1.5)
