"""OrderTender beyond the happy round: take-over, failed and repeated results, transfers."""

from __future__ import annotations

import itertools

from tendernet.agent.planning.credit import CreditParams
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.protocol.fleet import TimingSettings
from tendernet.protocol.messages import (
    Award,
    Awarded,
    CallForBids,
    Cancel,
    Capabilities,
    Confirm,
    CreditUpdate,
    JobSpec,
    Order,
    Result,
)

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


JOBS = [JobSpec(job_id=f"j{k}", kind="pick" if k % 2 else "move", at=(float(k), 0.0)) for k in range(4)]
ORDER = Order(sender="f", msg_id="o", order_id="o", jobs=JOBS)


def caps(*robots: str) -> dict[str, Capabilities]:
    return {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=1.0, position=(0.0, 0.0))
            for r in robots}


def result(robot: str, job: str, ok: bool) -> Result:
    return Result(sender=robot, msg_id=nid(), robot=robot, order_id="o", job_id=job, completed=ok)


def allocated(assigned: dict[str, str]) -> OrderTender:
    return OrderTender(order=ORDER, me="t", next_id=nid, pool={}, assigned=dict(assigned))


def test_take_over_rebuilds_the_pool_and_assignment_from_what_live_robots_hold():
    held = {"j0": "a", "j2": "b", "other-order-job": "a"}
    t = OrderTender.take_over(ORDER, "b", held, nid, timing=TimingSettings(bid_deadline_s=1.0),
                            credit_params=CreditParams(xi=3.0))
    assert t.me == "b" and t.assigned == {"j0": "a", "j2": "b"}
    assert sorted(t.pool) == ["j1", "j3"] and t.phase == "idle" and t.credit_params.xi == 3.0
    out = t.tick(0.0, caps("a", "b"))  # the new tenderer goes on with the jobs nobody holds
    cfp = out[0].msg
    assert isinstance(cfp, CallForBids) and cfp.tenderer == "b" and sorted(j.job_id for j in cfp.pool) == ["j1", "j3"]
    everyone = OrderTender.take_over(ORDER, "b", {j.job_id: "a" for j in JOBS}, nid)
    assert everyone.pool == {} and everyone.wants_improvement()  # nothing to tender: straight to improving
    nobody = OrderTender.take_over(ORDER, "b", {}, nid)
    assert sorted(nobody.pool) == [j.job_id for j in JOBS] and nobody.assigned == {}


def test_a_failed_result_puts_the_job_back_and_halves_the_credit():
    t = allocated({j.job_id: "a" for j in JOBS})
    assert t.tick(0.0, caps("a")) == [] and t.phase == "done"
    out = t.on_result(result("a", "j1", False), 1.0)
    assert "j1" in t.pool and "j1" not in t.assigned and t.phase == "idle"
    assert t.credit[("a", "pick")] == 2.5  # (7): 5 / 2
    assert [(s.dest, type(s.msg).__name__, s.msg.credit) for s in out] == [("news", "CreditUpdate", 2.5)]
    out = t.tick(1.0, caps("a", "b"))  # a new round for it
    assert t.phase == "collecting" and [j.job_id for j in out[0].msg.pool] == ["j1"]
    assert t.on_result(result("b", "j3", False), 1.1) == []  # a failure from a robot that does not hold it
    assert t.assigned["j3"] == "a" and "j3" not in t.pool


def test_on_result_is_idempotent():
    t = allocated({"j0": "a", "j1": "a", "j2": "b", "j3": "b"})
    first = t.on_result(result("a", "j1", True), 1.0)
    again = t.on_result(result("a", "j1", True), 2.0)  # the robot repeats its result
    late_failure = t.on_result(result("a", "j1", False), 3.0)
    updates = [s.msg for s in first + again + late_failure if isinstance(s.msg, CreditUpdate)]
    assert len(updates) == 1 and updates[0].credit == 7.0
    assert t.credit[("a", "pick")] == 7.0  # not 9.0
    assert "j1" in t.completed and t.assigned["j1"] == "a" and "j1" not in t.pool
    t.on_result(result("a", "j3", True), 4.0)  # a pick job of b done by a (a transfer raced): a's credit
    assert t.credit[("a", "pick")] == 9.0 and t.assigned["j3"] == "a"


def test_a_transfer_awards_the_new_holder_then_cancels_the_old_one():
    t = allocated({"j0": "a", "j1": "a", "j2": "b", "j3": "b"})
    live = caps("a", "b", "c")
    t.start_transfers([("j0", "a", "c"), ("j2", "a", "c"), ("j3", "b", "c")], 0.0)  # j2 is b's: dropped
    assert [tr[0] for tr in t.transfers] == ["j0", "j3"]
    holders = {j: {r} for j, r in t.assigned.items()}  # what the robots hold
    now = 0.0
    for _ in range(20):
        out = t.tick(now, live)
        for s in out:
            if isinstance(s.msg, Award):
                holders[s.msg.job.job_id].add(s.msg.robot)  # adopted before the confirmation
                assert t.assigned[s.msg.job.job_id] != s.msg.robot  # the old holder still has it
                for reply in t.on_confirm(Confirm(sender=s.msg.robot, msg_id=nid(), order_id="o",
                                                  round=s.msg.round, robot=s.msg.robot,
                                                  job_id=s.msg.job.job_id), now):
                    if isinstance(reply.msg, Cancel):
                        holders[reply.msg.job_id].discard(reply.msg.robot)
                    else:
                        assert isinstance(reply.msg, Awarded) and reply.dest == "news"
            for j, hs in holders.items():
                assert hs, f"{j} without a holder"
        now += 0.1
        if t.settled():
            break
    assert t.settled()
    assert t.assigned == {"j0": "c", "j1": "a", "j2": "b", "j3": "c"}
    assert holders == {j: {r} for j, r in t.assigned.items()}  # exactly one holder each
    assert t.awards == 0 and t.pool == {}  # transfers are not new awards


def test_a_transfer_to_a_silent_robot_leaves_the_job_with_its_holder():
    t = OrderTender(order=ORDER, me="t", next_id=nid, pool={}, assigned={j.job_id: "a" for j in JOBS},
                    timing=TimingSettings(confirm_deadline_s=0.5, award_retries=2))
    t.start_transfers([("j0", "a", "c")], 0.0)
    live = caps("a", "c")
    sent = []
    for k in range(20):
        sent += t.tick(k * 0.3, live)
    assert [type(s.msg).__name__ for s in sent] == ["Award", "Award", "Cancel"]
    assert sent[-1].target == "c"  # only the silent one is told to let go
    assert t.assigned["j0"] == "a" and t.settled()
