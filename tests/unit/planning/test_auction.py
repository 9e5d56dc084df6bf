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
from tendernet.agent.planning.ga import GAParams, GAResult
from tendernet.agent.planning.problem import TaskList
from tendernet.agent.planning.route import cheapest_insertion, route_cost
from tendernet.agent.planning.stop import Deadline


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
    tl = TaskList(0, executing=anchor, pending=pending)
    pool = price_pool(d, tl, tasks, np.full(6, 0.5), rng,
                      GAParams(population=30, elite=15, generations=20), AuctionParams())
    old = committed + route_cost(d, anchor, pending)
    for k, t in enumerate(pool.tasks):
        order = pool.orders[k]
        assert sorted(order.tolist()) == sorted([*pending.tolist(), int(t)])
        assert pool.new_costs[k] == pytest.approx(committed + route_cost(d, anchor, order))
        assert pool.bids[k] == pytest.approx(bid_value(pool.new_costs[k], old, 6, 0.5, AuctionParams()))


def _insertion_prices(d, tl, tasks, params):
    """Every task's cheapest-insertion price: the bid (14) before any GA re-ordering."""
    old = tl.cost(d)
    _, extra = cheapest_insertion(d, tl.anchor, tl.pending, tasks)
    return old + extra, bid_value(old + extra, old, len(tl.open_tasks()) + 1, np.zeros(tasks.size), params)


def test_price_pool_with_top_k_still_prices_every_task(rng):
    d = distance_matrix(rng.random((10, 2)) * 10)
    tl, tasks, params = TaskList(0, pending=np.array([1, 2, 3])), np.arange(4, 10), AuctionParams(price_top_k=2)
    pool = price_pool(d, tl, tasks, np.zeros(6), rng, GAParams(population=20, elite=10, generations=10), params)
    assert pool.tasks.size == 6 and np.isfinite(pool.bids).all()
    ins_costs, ins_bids = _insertion_prices(d, tl, tasks, params)
    ga_priced = np.argsort(ins_bids, kind="stable")[:2]
    rest = np.setdiff1d(np.arange(6), ga_priced)
    # the tasks the GA did not see keep exactly their insertion price (the documented upper bound)
    assert pool.new_costs[rest] == pytest.approx(ins_costs[rest], abs=0, rel=0)
    assert pool.bids[rest] == pytest.approx(ins_bids[rest], abs=0, rel=0)
    assert (pool.new_costs[ga_priced] <= ins_costs[ga_priced] + 1e-12).all()


def test_price_pool_with_a_deadline_already_past_prices_every_task_at_its_insertion(rng):
    d = distance_matrix(rng.random((12, 2)) * 10)
    tl, tasks, params = TaskList(0, pending=np.array([1, 2, 3, 4])), np.arange(5, 12), AuctionParams()
    past = Deadline(at=0.0, clock=lambda: 1.0)
    pool = price_pool(d, tl, tasks, np.zeros(tasks.size), rng, GAParams(), params, stop=past)
    ins_costs, ins_bids = _insertion_prices(d, tl, tasks, params)
    assert pool.tasks.tolist() == tasks.tolist()
    assert pool.new_costs == pytest.approx(ins_costs, abs=0, rel=0)
    assert pool.bids == pytest.approx(ins_bids, abs=0, rel=0)
    for k, t in enumerate(tasks):
        assert pool.new_costs[k] == pytest.approx(route_cost(d, 0, pool.orders[k]))
        assert int(t) in pool.orders[k].tolist()


def test_price_pool_cut_short_never_prices_above_the_insertion(rng, monkeypatch):
    """A deadline mid-run can leave the GA behind the insertion it started from (the
    paper's seeding omits it): under a stop, the better of the two is kept."""
    import tendernet.agent.planning.auction as auction

    def behind(dist, starts, genes, rng, params, base_costs=None, stop=None):  # a GA cut short
        orders = genes[:, ::-1].copy()
        costs = np.array([route_cost(dist, int(s), o) for s, o in zip(starts, orders, strict=True)])
        return GAResult(orders, costs, 1, costs[None, :])

    monkeypatch.setattr(auction, "order_tasks", behind)
    d = distance_matrix(np.array([[0.0, 0.0]] + [[float(x), 0.0] for x in range(1, 9)] + [[4.5, 0.1], [7.5, 0.1]]))
    tl, tasks, params = TaskList(0, pending=np.arange(1, 9)), np.array([9, 10]), AuctionParams()
    ins_costs, ins_bids = _insertion_prices(d, tl, tasks, params)
    never = Deadline(at=float("inf"), clock=lambda: 0.0)
    pool = price_pool(d, tl, tasks, np.zeros(2), rng, GAParams(), params, stop=never)
    assert pool.new_costs == pytest.approx(ins_costs, abs=0, rel=0)
    assert pool.bids == pytest.approx(ins_bids, abs=0, rel=0)
    # without a stop the GA's (full) result is the price, as in the paper's procedure
    unbounded = price_pool(d, tl, tasks, np.zeros(2), rng, GAParams(), params)
    assert (unbounded.new_costs > ins_costs).all()


def test_price_pool_takes_the_robot_list_state(rng):
    """The list state is the TaskList: executing task first, committed leg counted once."""
    d = distance_matrix(rng.random((8, 2)) * 10)
    tl = TaskList(0, executing=1, pending=np.array([2, 3]))
    pool = price_pool(d, tl, np.array([4, 5]), np.zeros(2), rng, GAParams(generations=0), AuctionParams())
    for k, t in enumerate((4, 5)):
        assert pool.orders[k][0] != 1  # the pending part only: the anchor is not repeated
        assert pool.new_costs[k] == pytest.approx(d[0, 1] + route_cost(d, 1, pool.orders[k]))
        assert sorted(pool.orders[k].tolist()) == [2, 3, t]


def test_bad_auction_weights_are_rejected():
    with pytest.raises(ValueError, match=r"score_weight outside \[0, 1\] not understood \(1.5\)\."):
        AuctionParams(score_weight=1.5)
    with pytest.raises(ValueError, match=r"price_top_k < 1 not understood \(0\)\."):
        AuctionParams(price_top_k=0)
