"""What a bidder computes to price a pool (issue 10): the bordered cost matrix and the
per-job facts it remembers must price exactly as the full computation did."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tendernet.agent.planning.auction import AuctionParams
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.protocol.messages import Award, Bid, CallForBids, HeldContract, JobSpec

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


def pool_of(rng: np.random.Generator, n: int, prefix: str = "j") -> list[JobSpec]:
    return [JobSpec(job_id=f"{prefix}{k}", at=(float(x), float(y)), service_s=float(s),
                    requires={"move": 1.0} if k % 5 else {"lift": 1.0})
            for k, (x, y, s) in enumerate(rng.uniform(0, 30, (n, 3)))]


def bidder(metric: str, objective: str, budget: float | None, seed: int) -> Bidder:
    return Bidder(RobotSpec("r", (1.0, 2.0), 1.5, {"move": 1.0}), metric, np.random.default_rng(seed),
                  next_id=nid, objective=objective, pricing_budget_s=budget,
                  auction=AuctionParams(price_top_k=8))


@pytest.mark.parametrize(("metric", "objective", "budget"), [
    ("euclidean", "makespan", 0.0), ("manhattan", "distance", 0.0),
    ("euclidean", "distance", None), ("manhattan", "makespan", None)])  # None: the GA re-orders too
def test_the_bordered_matrix_prices_every_task_as_the_full_one(metric, objective, budget, monkeypatch):
    rng = np.random.default_rng(7)
    pool, held = pool_of(rng, 60), pool_of(rng, 6, "h")
    priced = []
    node_costs = Bidder._node_costs
    for full in (False, True):
        b = bidder(metric, objective, budget, seed=3)
        b.held = [HeldContract(order_id="x", job=j, tenderer="t") for j in held if "move" in j.requires]
        if full:  # what pricing computed before: every cost, the pooled jobs' among themselves too
            monkeypatch.setattr(Bidder, "_node_costs", lambda self, extra, among_extra=True:
                                node_costs(self, extra, True))
        p = b._price("o", pool).priced
        priced.append((p.tasks, p.bids, p.new_costs, p.orders))
    for got, want in zip(*priced, strict=True):
        np.testing.assert_array_equal(got, want)


def test_the_pooled_jobs_costs_among_themselves_are_never_computed_for_pricing():
    b = bidder("euclidean", "makespan", 0.0, seed=0)
    pool = [j for j in pool_of(np.random.default_rng(1), 20) if "move" in j.requires]
    dist = b._node_costs(pool, among_extra=False)
    assert np.isnan(dist[1:, 1:][~np.eye(len(pool), dtype=bool)]).all()  # nothing but the border
    full = b._node_costs(pool)
    np.testing.assert_array_equal(dist[0], full[0])
    np.testing.assert_array_equal(dist[:, 0], full[:, 0])


def test_a_job_id_used_again_with_another_job_is_looked_at_afresh():
    """The remembered facts (capable, service time) belong to a job's spec, not its id: an
    order id reused later, or a tenderer that changes a job, is priced from what it says now."""
    b = bidder("euclidean", "makespan", 0.0, seed=0)
    near = JobSpec(job_id="j", at=(2.0, 2.0), requires={"move": 1.0}, service_s=1.0)
    far = JobSpec(job_id="k", at=(20.0, 2.0), requires={"move": 1.0})
    cfp = CallForBids(sender="t", msg_id=nid(), order_id="o", round=1, tenderer="t", pool=[near, far])
    first = b.on_cfp(cfp)
    assert isinstance(first, Bid) and first.job_id == "j"
    b.on_award(Award(sender="t", msg_id=nid(), order_id="q", round=1, robot="r", job=far))  # the list changed
    lifted = JobSpec(job_id="j", at=(2.0, 2.0), requires={"lift": 1.0})  # "j" again, a job it cannot do
    again = b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id="o", round=2, tenderer="t",
                                 pool=[lifted, JobSpec(job_id="k", at=(20.0, 2.0), requires={"move": 1.0})]))
    assert isinstance(again, Bid) and again.job_id == "k"
    slow = JobSpec(job_id="j", at=(2.0, 2.0), requires={"move": 1.0}, service_s=500.0)
    assert b._seconds_of("o", [slow])[0] == 500.0 and b._seconds_of("o", [near])[0] == 1.0
