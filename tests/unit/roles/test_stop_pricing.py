"""The bidder and the improvement step price jobs with stops as the planner does.

A stop job is entered at its ``at`` and left from its last stop, its internal route
and every stop's dwell counted (planning/jobs.py).  The prices are checked against the
route driven point by point, so a bidder that priced only ``at`` fails.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.improve import plan_transfers
from tendernet.protocol.messages import Award, Bid, CallForBids, Capabilities, Contracts, HeldContract, JobSpec
from tendernet.protocol.types import Stop

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


# an order job: pick at (2, 0), then at (2, 3) (2 pieces), drop at (0, 3): internal route 3 + 2
ORDER = JobSpec(job_id="o1", kind="pick", at=(2.0, 0.0), service_s=5.0, pieces=1,
                stops=[Stop(at=(2.0, 3.0), service_s=10.0, pieces=2), Stop(at=(0.0, 3.0), service_s=4.0)])
POINT = JobSpec(job_id="p1", at=(0.0, 4.0), service_s=1.0)


def _bidder(objective: str = "distance") -> Bidder:
    return Bidder(RobotSpec("r", (0.0, 0.0), 0.5, {"move": 1}), "euclidean", np.random.default_rng(0),
                  next_id=nid, objective=objective)


def _cfp(*jobs: JobSpec, order: str = "o") -> CallForBids:
    return CallForBids(sender="t", msg_id=nid(), order_id=order, round=1, tenderer="t", pool=list(jobs))


def test_the_price_of_a_stop_job_counts_its_internal_route_and_all_its_dwell():
    b = _bidder()
    bid = b.on_cfp(_cfp(ORDER))
    assert isinstance(bid, Bid)
    assert bid.new_cost == pytest.approx(2.0 + 3.0 + 2.0)  # to `at`, then inside the job
    # the approach (2) at speed, the internal route (3 + 2) carrying goods at 2/3 of it (Table 7)
    assert bid.completion_s == pytest.approx(2.0 / 0.5 + 5.0 / (0.5 * 2 / 3) + 5.0 + 10.0 + 4.0)


def test_after_a_stop_job_the_next_leg_starts_at_its_last_stop():
    b = _bidder()
    b.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=1, robot="r", job=ORDER))
    bid = b.on_cfp(_cfp(POINT, order="q"))
    assert isinstance(bid, Bid)
    # best of: after the order job (7 + |(0,3)-(0,4)| = 8) or before it (4 + |(0,4)-(2,0)| + 5)
    assert bid.new_cost == pytest.approx(8.0)
    assert b.current_cost() == pytest.approx(7.0)
    b.complete(b.held[0])
    assert b.robot.start == (0.0, 3.0)  # where the job ended, not its `at`


def test_the_makespan_price_counts_every_stop_s_dwell():
    b = _bidder("makespan")
    b.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=1, robot="r", job=ORDER))
    bid = b.on_cfp(_cfp(POINT, order="q"))
    assert isinstance(bid, Bid)
    loaded = 5.0 / (0.5 * 2 / 3) - 5.0 / 0.5  # the internal route's extra time carrying the goods
    assert bid.current_s == pytest.approx(7.0 / 0.5 + loaded + 19.0)
    assert bid.completion_s == pytest.approx(8.0 / 0.5 + loaded + 19.0 + 1.0)


def _caps(robot: str, at: tuple[float, float]) -> Capabilities:
    return Capabilities(sender=robot, msg_id=nid(), robot=robot, capabilities={"move": 1}, speed=1.0, position=at)


def _transfers(b_at: tuple[float, float]) -> list:
    # robot a at the origin holds an order job entered at (0, 1) and left at (10, 1), then a
    # point job at (10, 2); robot b stands at ``b_at`` and holds nothing
    order = JobSpec(job_id="j1", at=(0.0, 1.0), stops=[Stop(at=(10.0, 1.0))])
    point = JobSpec(job_id="j2", at=(10.0, 2.0))
    caps = {"a": _caps("a", (0.0, 0.0)), "b": _caps("b", b_at)}
    held = [HeldContract(order_id="o", job=order, tenderer="a"), HeldContract(order_id="o", job=point, tenderer="a")]
    contracts = {"a": Contracts(sender="a", msg_id=nid(), robot="a", contracts=held),
                 "b": Contracts(sender="b", msg_id=nid(), robot="b", contracts=[])}
    return plan_transfers("o", caps, contracts, "euclidean", np.random.default_rng(0), objective="distance")


def test_the_improvement_step_counts_a_stop_job_from_its_last_stop():
    # a drives 1 + 10 (inside j1) + 1: j2 is one metre from where j1 ends.  Given to b at
    # (10, 3), b drives 1 and a 11: no gain, so nothing moves.  Priced as if j1 ended at
    # its `at`, j2 would look 10 m away from a and be moved.
    assert _transfers((10.0, 3.0)) == []
    # with b right at j2, the move gains 1 m: it is proposed
    assert _transfers((10.0, 2.0)) == [("j2", "a", "b")]


def test_the_makespan_improvement_counts_the_dwell_at_every_stop():
    # a holds j1 (100 s of arm work at its stop) and then j2 nearby; b stands 7 m from j2.
    # Counting the stop's dwell, a finishes at 103 s, and giving j2 to b ends the batch at
    # 102 s; counting only `at` (no dwell), a would finish at 3 s and the move would hurt.
    j1 = JobSpec(job_id="j1", at=(0.0, 1.0), stops=[Stop(at=(0.0, 2.0), service_s=100.0)])
    j2 = JobSpec(job_id="j2", at=(0.0, 3.0))
    caps = {"a": _caps("a", (0.0, 0.0)), "b": _caps("b", (0.0, 10.0))}
    held = [HeldContract(order_id="o", job=j1, tenderer="a"), HeldContract(order_id="o", job=j2, tenderer="a")]
    contracts = {"a": Contracts(sender="a", msg_id=nid(), robot="a", contracts=held),
                 "b": Contracts(sender="b", msg_id=nid(), robot="b", contracts=[])}
    moves = plan_transfers("o", caps, contracts, "euclidean", np.random.default_rng(0), objective="makespan")
    assert moves == [("j2", "a", "b")]
