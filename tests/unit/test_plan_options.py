"""PlanOptions: checked where built; price_top_k is an int, None (all) or "auto" (the method's)."""

import numpy as np
import pytest

from tendernet.agent.planner import PlanOptions, allocate, problem_from_instance
from tendernet.agent.planning.auction import AuctionParams


def test_auto_top_k_is_8_with_the_polish_and_all_without():
    auto = PlanOptions()
    assert auto.price_top_k == "auto"
    assert auto.top_k(polish=True) == 8
    assert auto.top_k(polish=False) is None
    assert PlanOptions(price_top_k=None).top_k(polish=True) is None
    assert PlanOptions(price_top_k=np.int64(3)).top_k(polish=False) == 3


@pytest.mark.parametrize(("bad", "message"), [
    (dict(price_top_k=-1), r"price_top_k not an int >= 1, None or 'auto' not understood \(-1\)\."),
    (dict(price_top_k=0), r"price_top_k not an int >= 1, None or 'auto' not understood \(0\)\."),
    (dict(price_top_k="all"), r"price_top_k not an int >= 1, None or 'auto' not understood \('all'\)\."),
    (dict(price_top_k=True), r"price_top_k not an int >= 1, None or 'auto' not understood \(True\)\."),
    (dict(population=1), r"population < 2 not understood \(1\)\."),
    (dict(generations=-3), r"generations < 0 not understood \(-3\)\."),
    (dict(auction={"score_weight": 0.5}), r"auction not an AuctionParams not understood"),
])
def test_bad_plan_options_name_themselves(bad, message):
    with pytest.raises(ValueError, match=message):
        PlanOptions(**bad)


def test_the_auction_options_reach_the_allocator(fig10):
    problem = problem_from_instance(fig10)
    base = allocate(problem, fig10, "aga-cnp", 0, PlanOptions(paper_only=True, population=10, generations=5))
    other = allocate(problem, fig10, "aga-cnp", 0, PlanOptions(paper_only=True, population=10, generations=5,
                                                               auction=AuctionParams(score_weight=1.0)))
    assert base.routes != other.routes
