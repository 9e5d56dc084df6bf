"""Orders that finish far apart: each is taken from the answers given when it was through.

Every peer forgets an order a minute after it is done, so the robots' answers at the end of
a long run no longer carry the first orders' completed contracts (issue 8, bounded memory).
"""

from __future__ import annotations

from tendernet.agent.runtime.feeder import merged_contracts
from tendernet.protocol.messages import Contracts, HeldContract, JobSpec


def _c(robot: str, *held: tuple[str, str, bool], credit: float = 5.0) -> Contracts:
    return Contracts(sender=robot, msg_id="m", robot=robot, credit={"move": credit},
                     contracts=[HeldContract(order_id=o, job=JobSpec(job_id=j, at=(0.0, 0.0)), tenderer="r1", done=d)
                                for o, j, d in held])


def test_each_order_s_contracts_come_from_when_it_was_through_the_rest_from_the_latest():
    first = {"r1": _c("r1", ("a", "j1", True), ("b", "k1", False)), "r2": _c("r2", ("a", "j2", True))}
    # a minute later order a is forgotten by everyone; b is done now
    later = {"r1": _c("r1", ("b", "k1", True), credit=7.0), "r2": _c("r2", ("b", "k2", True))}
    out = merged_contracts({"a": first, "b": later})
    assert [(h.order_id, h.job.job_id, h.done) for h in out["r1"].contracts] == [("a", "j1", True), ("b", "k1", True)]
    assert [(h.order_id, h.job.job_id) for h in out["r2"].contracts] == [("a", "j2"), ("b", "k2")]
    assert out["r1"].credit == {"move": 7.0}  # the latest answer's


def test_a_robot_that_holds_nothing_of_the_orders_is_still_listed():
    out = merged_contracts({"a": {"r1": _c("r1", ("a", "j1", True)), "r3": _c("r3")}})
    assert set(out) == {"r1", "r3"} and out["r3"].contracts == []
