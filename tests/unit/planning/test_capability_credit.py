import numpy as np
import pytest

from tendernet.agent.planning.capability import capability_matrix, capable, capable_one, eligible_bidders
from tendernet.agent.planning.credit import CreditParams, CreditTable, credit_bid, normalised_credit, update_credit


def test_capability_filter_formula_4_sec41_tables():
    # Table 3: qim = compute 3, move 1, crawl 2, talk 2; qiz = compute 2, move 1, unloading 2
    qim = {"compute": 3, "move": 1, "crawl": 2, "unloading": 0, "talk": 2}
    qiz = {"compute": 2, "move": 1, "crawl": 0, "unloading": 2, "talk": 0}
    move, load, unload = {"move": 1}, {"move": 1, "crawl": 1}, {"move": 1, "unloading": 1}
    b, q, names = capability_matrix([qim, qiz], [move, load, unload])
    assert "crawl" in names
    mask = capable(b, q)
    assert mask.tolist() == [[True, True, False], [True, False, True]]
    assert eligible_bidders(mask, 1).tolist() == [0]
    assert eligible_bidders(mask, 2).tolist() == [1]


def test_missing_capability_counts_as_zero():
    b, q, _ = capability_matrix([{}], [{"grasp": 1}, {}])
    assert capable(b, q).tolist() == [[False, True]]


def test_credit_bid_formula_6_hand_computed():
    # C = 10, CrV = 5, alpha = 0.3, beta = 10 -> 10 * (1 - 0.3 * 0.5) = 8.5
    assert credit_bid(10.0, 5.0, 0.3, 10.0) == pytest.approx(8.5)
    assert normalised_credit(7.0, 10.0) == pytest.approx(0.7)
    # more credit, lower bid: credit can beat a shorter distance
    assert credit_bid(5.0, 10.0, 0.3, 10.0) < credit_bid(4.0, 0.0, 0.3, 10.0)


def test_credit_update_formula_7_and_bounds():
    assert update_credit(5.0, True, xi=2.0, beta=10.0) == 7.0
    assert update_credit(5.0, False, xi=2.0, beta=10.0) == 2.5
    assert update_credit(9.5, True, xi=2.0, beta=10.0) == 10.0  # capped at beta
    assert update_credit(0.0, False, xi=2.0, beta=10.0) == 0.0


def test_credit_table_per_robot_and_kind():
    t = CreditTable(3, initial=5, xi=2, beta=10)
    t.record(1, "move", True)
    t.record(1, "move", True)
    t.record(2, "load", False)
    assert t.of(1, "move") == 9.0
    assert t.of(0, "move") == 5.0
    assert t.of(2, "load") == 2.5
    assert t.of(1, "load") == 5.0  # per kind
    assert np.allclose(t.normalised(["move", "load"])[1], [0.9, 0.5])


def test_capable_one_is_formula_4_for_one_robot_and_agrees_with_the_matrix():
    qim = {"compute": 3, "move": 1, "crawl": 2}
    reqs = [{"move": 1}, {"move": 1, "crawl": 1}, {"move": 1, "unloading": 1}, {}, {"crawl": 2}, {"crawl": 2.5}]
    assert [capable_one(qim, r) for r in reqs] == [True, True, False, True, True, False]
    b, q, _ = capability_matrix([qim], reqs)
    assert capable(b, q)[0].tolist() == [capable_one(qim, r) for r in reqs]


@pytest.mark.parametrize(("bad", "message"), [
    (dict(alpha=1.5), r"credit alpha = 1.5 not understood: must be within \[0, 1\]\."),
    (dict(beta=0.0), r"credit beta = 0.0 not understood: must be > 0\."),
    (dict(xi=-1.0), r"credit xi = -1.0 not understood: must be >= 0\."),
    (dict(initial=-2.0), r"credit initial = -2.0 not understood: must be >= 0\."),
])
def test_bad_credit_parameters_name_themselves(bad, message):
    with pytest.raises(ValueError, match=message):
        CreditParams(**bad)
