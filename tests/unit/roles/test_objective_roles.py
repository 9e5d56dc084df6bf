"""The fleet's objective in the roles: bidders price completion times, the tenderer scores
them in distance units (16)-(17), the improvement step minimises the makespan."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tendernet.agent.planning.auction import AuctionParams, bid_value
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.improve import plan_transfers
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.protocol.messages import Award, Bid, CallForBids, Capabilities, Contracts, HeldContract, JobSpec, Order

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


@pytest.mark.parametrize(("objective", "new", "old"), [("distance", 3.0, 0.0), ("makespan", 3.0 / 0.5 + 4.0, 0.0)])
def test_a_bidder_prices_what_the_fleet_minimises(objective, new, old):
    b = Bidder(RobotSpec("r", (0.0, 0.0), 0.5, {}), "euclidean", np.random.default_rng(0), next_id=nid,
               objective=objective)
    job = JobSpec(job_id="j", at=(3.0, 0.0), service_s=4.0)
    bid = b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id="o", round=1, tenderer="t", pool=[job]))
    assert isinstance(bid, Bid)
    assert bid.bid == pytest.approx(float(bid_value(new, old, 1, 0.5, b.auction)))  # credit 5 of beta 10
    assert bid.new_cost == pytest.approx(3.0) and bid.completion_s == pytest.approx(10.0)


@pytest.mark.parametrize(("objective", "winner"), [("distance", "b"), ("makespan", "a")])
def test_the_tenderer_scales_completion_time_bids_to_distance_units(objective, winner):
    # speeds 2: a completion-time bid of 1 s weighs as 2 m against the increment (16)
    jobs = [JobSpec(job_id="j0", at=(1.0, 0.0)), JobSpec(job_id="j1", at=(2.0, 0.0))]
    t = OrderTender(order=Order(sender="f", msg_id="o", order_id="o", jobs=jobs), me="t", next_id=nid,
                    auction=AuctionParams(), objective=objective)
    live = {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=2.0, position=(0.0, 0.0))
            for r in ("a", "b")}
    cfp = t.tick(0.0, live)[0].msg
    for robot, job, bid, completion in (("a", "j0", 1.0, 2.0), ("b", "j1", 2.5, 1.0)):
        t.on_answer(Bid(sender=robot, msg_id=nid(), order_id="o", round=cfp.round, robot=robot, job_id=job,
                        bid=bid, new_cost=1.0, completion_s=completion, current_s=0.0))
    # distance: a 0.5 * 1 + 0.5 * 4 = 2.5 > b 0.5 * 2.5 + 0.5 * 2 = 2.25; makespan: a 3 < b 3.5
    award = t.tick(0.1, live)[0].msg
    assert isinstance(award, Award) and award.robot == winner


CAPS = {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=1.0, position=p)
        for r, p in {"a": (0.0, 0.0), "b": (4.0, 0.0)}.items()}
SLOW = [JobSpec(job_id=f"s{k}", at=(0.0, float(k + 1)), service_s=10.0) for k in range(4)]


def contracts(held: dict[str, list[JobSpec]], executing: dict[str, int] | None = None) -> dict[str, Contracts]:
    return {r: Contracts(sender=r, msg_id="l", robot=r, executing=(executing or {}).get(r, 0),
                         contracts=[HeldContract(order_id="o", job=j, tenderer="t") for j in jobs])
            for r, jobs in held.items()}


def finish(held: dict[str, list[JobSpec]]) -> float:
    out = 0.0
    for r, jobs in held.items():
        pts = [CAPS[r].position, *[j.at for j in jobs]]
        legs = sum(float(np.hypot(*np.subtract(q, p))) for p, q in itertools.pairwise(pts))
        out = max(out, legs / CAPS[r].speed + sum(j.service_s for j in jobs))
    return out


def moved(held, transfers):
    out = {r: list(js) for r, js in held.items()}
    for job_id, old, new in transfers:
        job = next(j for j in out[old] if j.job_id == job_id)
        out[old].remove(job)
        out[new].append(job)
    return out


def test_the_improvement_step_shares_out_the_dwell_under_the_makespan_only():
    held = {"a": list(SLOW), "b": []}  # the shortest plan: a does all four (4 m, 40 s of dwell)
    assert plan_transfers("o", CAPS, contracts(held), "euclidean", np.random.default_rng(0)) == []
    transfers = plan_transfers("o", CAPS, contracts(held), "euclidean", np.random.default_rng(0),
                               objective="makespan")
    assert transfers and all(old == "a" and new == "b" for _, old, new in transfers)
    assert finish(moved(held, transfers)) < 0.7 * finish(held)


def test_the_makespan_step_leaves_the_executing_job_and_counts_it():
    held = {"a": list(SLOW), "b": []}
    transfers = plan_transfers("o", CAPS, contracts(held, executing={"a": 1}), "euclidean",
                               np.random.default_rng(0), objective="makespan")
    assert transfers and "s0" not in {job for job, _, _ in transfers}
