"""The bidder against the clock (issue 10): pricing within what is left of the round, and the
winner pricing the next pool before the next call for bids comes."""

from __future__ import annotations

import itertools

import numpy as np

import tendernet.agent.planning.auction as auction
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.protocol.messages import Award, Bid, CallForBids, Confirm, JobSpec

_ids = itertools.count()
JOBS = [JobSpec(job_id=f"j{k}", at=(float(k), float(k % 3))) for k in range(1, 9)]


def nid() -> str:
    return f"m{next(_ids)}"


class Clock:
    def __init__(self, t: float = 100.0) -> None:
        self.t = t

    def __call__(self) -> float:
        return self.t


def bidder(clock: Clock | None = None, budget: float | None = None) -> Bidder:
    b = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid,
               clock=clock or Clock(), pricing_budget_s=budget)
    # a list long enough that pricing runs the GA (it needs 3 tasks)
    for k, job in enumerate(JOBS[:3]):
        pool = JOBS[k:]
        b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id="o", round=k + 1, tenderer="t", pool=pool))
        assert isinstance(b.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=k + 1, robot="r", job=job)),
                          Confirm)
    return b


def count_ga(monkeypatch) -> list[int]:
    calls: list[int] = []
    real = auction.order_tasks

    def spy(*a, **kw):
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(auction, "order_tasks", spy)
    return calls


def test_a_call_for_bids_that_waited_past_its_budget_is_bid_at_once_from_the_insertions(monkeypatch):
    clock = Clock()
    b = bidder(clock, budget=0.5)
    generations: list[int] = []
    real = auction.order_tasks

    def spy(*a, stop=None, **kw):
        res = real(*a, stop=stop, **kw)
        generations.append(res.generations if hasattr(res, "generations") else -1)
        return res

    monkeypatch.setattr(auction, "order_tasks", spy)
    cfp = CallForBids(sender="t", msg_id=nid(), order_id="o", round=9, tenderer="t", pool=JOBS[3:])
    # received 0.6 s ago (it waited behind other work of the loop): nothing of the budget is left
    bid = b.on_cfp(cfp, received_at=clock() - 0.6)
    assert isinstance(bid, Bid)
    assert generations == []  # no GA at all: every task at its insertion price, bid before the deadline


def test_a_call_for_bids_received_now_is_priced_with_the_ga(monkeypatch):
    clock = Clock()
    b = bidder(clock, budget=0.5)
    calls = count_ga(monkeypatch)
    cfp = CallForBids(sender="t", msg_id=nid(), order_id="o", round=9, tenderer="t", pool=JOBS[3:])
    assert isinstance(b.on_cfp(cfp, received_at=clock()), Bid)
    assert calls == [1]


def test_the_winner_prices_the_next_pool_before_the_next_call_comes(monkeypatch):
    b = bidder()
    pool = JOBS[3:]
    bid = b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id="o", round=4, tenderer="t", pool=pool))
    assert isinstance(bid, Bid)
    won = next(j for j in pool if j.job_id == bid.job_id)
    b.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=4, robot="r", job=won))
    b.prefetch("o")  # what the agent calls once its confirmation is sent
    calls = count_ga(monkeypatch)
    rest = [j for j in pool if j.job_id != won.job_id]
    assert isinstance(b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id="o", round=5, tenderer="t",
                                           pool=rest)), Bid)
    assert calls == []  # answered from the pool priced while the confirmation travelled


def test_an_award_of_a_transfer_prefetches_nothing(monkeypatch):
    b = bidder()
    calls = count_ga(monkeypatch)
    extra = JobSpec(job_id="x", at=(2.0, 2.0))
    b.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=9, robot="r", job=extra))  # not in any pool
    n = len(calls)
    b.prefetch("o")
    assert len(calls) == n


def _length(b: Bidder) -> float:
    pts = np.array([b.robot.start, *[h.job.at for h in b.held]])
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def _two_opt_gain(b: Bidder) -> float:
    """The best a 2-opt reversal of the open list would save (0: none shortens it)."""
    pts = np.array([b.robot.start, *[h.job.at for h in b.held]])
    base, best = _length(b), 0.0
    for i in range(1, len(pts) - 1):
        for j in range(i + 1, len(pts)):
            trial = np.concatenate([pts[:i], pts[i:j + 1][::-1], pts[j + 1:]])
            best = max(best, base - float(np.linalg.norm(np.diff(trial, axis=0), axis=1).sum()))
    return best


def test_a_list_grown_by_transfers_is_left_without_a_shortening_2_opt_move():
    rng = np.random.default_rng(5)
    b = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid)
    for k in range(40):  # awards of jobs never priced here: what the improvement step's transfers are
        job = JobSpec(job_id=f"t{k}", at=tuple(rng.uniform(0, 100, 2)))
        assert isinstance(b.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=k, robot="r", job=job)),
                          Confirm)
    assert _two_opt_gain(b) < 1e-6
    from tendernet.protocol.messages import Cancel

    b.on_cancel(Cancel(sender="t", msg_id=nid(), order_id="o", job_id="t7", robot="r"))  # a transfer's giver
    assert _two_opt_gain(b) < 1e-6
