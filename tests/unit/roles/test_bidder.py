"""Bidder paths the negotiation harness never reaches (it drops every news message)."""

from __future__ import annotations

import itertools

import numpy as np

from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.protocol.messages import Awarded, Bid, CallForBids, JobSpec

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


JOBS = [JobSpec(job_id=f"j{k}", at=(float(k), 0.0)) for k in (1, 2, 3)]


def priced_bidder() -> Bidder:
    b = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid)
    for order in ("o", "p"):
        bid = b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id=order, round=1, tenderer="t", pool=JOBS))
        assert isinstance(bid, Bid) and bid.job_id == "j1"
    return b


def awarded(order: str, job: str, robot: str) -> Awarded:
    return Awarded(sender="t", msg_id=nid(), order_id=order, round=1, awarded={job: robot})


def test_on_awarded_drops_the_job_from_that_order_s_bid_pool():
    b = priced_bidder()
    b.on_awarded(awarded("o", "j1", "other"))
    pool = b._pools["o"]
    assert sorted(pool.jobs) == ["j2", "j3"]
    best = pool.priced.best()
    assert best is not None and pool.order[int(pool.priced.tasks[best]) - 1] == "j2"  # the next cheapest
    assert sorted(b._pools["p"].jobs) == ["j1", "j2", "j3"]  # another order's pool is untouched
    b.on_awarded(awarded("o", "j1", "other"))  # repeated news: nothing more happens
    assert sorted(b._pools["o"].jobs) == ["j2", "j3"]
    # the next round's call (without j1) is answered from the trimmed pool, not re-priced
    cfp = CallForBids(sender="t", msg_id=nid(), order_id="o", round=2, tenderer="t", pool=JOBS[1:])
    bid = b.on_cfp(cfp)
    assert isinstance(bid, Bid) and bid.job_id == "j2" and b._pools["o"] is pool


def test_news_of_its_own_award_or_an_unknown_order_changes_no_pool():
    b = priced_bidder()
    b.on_awarded(awarded("o", "j1", "r"))  # its own: on_award handles it
    b.on_awarded(awarded("zzz", "j1", "other"))
    assert sorted(b._pools["o"].jobs) == ["j1", "j2", "j3"] and "zzz" not in b._pools
