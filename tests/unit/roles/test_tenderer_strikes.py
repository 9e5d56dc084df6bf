"""Strikes: a robot that declined or ignored a job ``TimingSettings.strikes`` times is not awarded it again.

The pure OrderTender, driven by hand on a fake time line: one job, two robots; ``a``
always bids cheaper than ``b``, so without strikes ``a`` would win every round for ever.
"""

from __future__ import annotations

import itertools

from tendernet.agent.roles.tenderer import OrderTender
from tendernet.protocol.fleet import TimingSettings
from tendernet.protocol.messages import Award, Bid, CallForBids, Cancel, Capabilities, Decline, JobSpec, Order

_ids = itertools.count()
JOB = JobSpec(job_id="j", at=(1.0, 0.0))
ORDER = Order(sender="f", msg_id="o", order_id="o", jobs=[JOB])
LIVE = {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=1.0, position=(0.0, 0.0))
        for r in ("a", "b")}
PRICE = {"a": 1.0, "b": 5.0}


def nid() -> str:
    return f"m{next(_ids)}"


def tender(strikes: int = 2) -> OrderTender:
    return OrderTender(order=ORDER, me="t", next_id=nid,
                       timing=TimingSettings(bid_deadline_s=1.0, confirm_deadline_s=0.5, award_retries=2,
                                             strikes=strikes, awards_per_round=1))


def bid(robot: str, rnd: int) -> Bid:
    return Bid(sender=robot, msg_id=nid(), order_id="o", round=rnd, robot=robot, job_id="j", bid=PRICE[robot],
               new_cost=PRICE[robot], completion_s=PRICE[robot], current_s=0.0)


def winner_of_a_round(t: OrderTender, now: float) -> str | None:
    """Open a round (unless the last tick did), both robots bid, close it: the robot awarded the job (None: none)."""
    t.tick(now, LIVE)
    assert t.phase == "collecting" and t.expected == {"a", "b"}
    for robot in ("a", "b"):
        t.on_answer(bid(robot, t.round))
    awards = [s.target for s in t.tick(now, LIVE) if isinstance(s.msg, Award)]
    assert len(awards) <= 1
    return awards[0] if awards else None


def test_a_robot_that_declined_a_job_twice_is_not_awarded_it_again():
    t = tender()
    now = 0.0
    for strike in (1, 2):
        assert winner_of_a_round(t, now) == "a"  # the cheaper bid wins ...
        t.on_decline(Decline(sender="a", msg_id=nid(), order_id="o", round=t.round, robot="a", job_id="j",
                             reason="no"), now + 0.1)
        assert t.strikes[("j", "a")] == strike and "j" in t.pool  # ... declines: struck, the job back in the pool
        now += 1.0
    assert winner_of_a_round(t, now) == "b"  # a's bid is still the cheaper one, but a is out of this job


def test_a_robot_that_never_confirms_is_struck_and_then_passed_over():
    t = tender()
    now = 0.0
    for strike in (1, 2):
        assert winner_of_a_round(t, now) == "a"
        resent = t.tick(now + 0.6, LIVE)  # past the confirm deadline: the award again (tries 2 of 2)
        assert [(s.target, type(s.msg).__name__) for s in resent] == [("a", "Award")]
        given_up = t.tick(now + 1.2, LIVE)  # silent after its last try: given up, struck, told to let go
        assert [(s.target, s.msg.job_id) for s in given_up if isinstance(s.msg, Cancel)] == [("a", "j")]
        assert t.strikes[("j", "a")] == strike and "j" in t.pool and "j" not in t.assigned
        now += 2.0
    assert winner_of_a_round(t, now) == "b"


def test_strikes_is_the_number_of_chances():
    t = tender(strikes=3)
    now = 0.0
    for _ in range(3):
        assert winner_of_a_round(t, now) == "a"
        t.on_decline(Decline(sender="a", msg_id=nid(), order_id="o", round=t.round, robot="a", job_id="j",
                             reason="no"), now + 0.1)
        now += 1.0
    assert winner_of_a_round(t, now) == "b"


def test_a_struck_robot_alone_gets_no_award_and_the_job_waits():
    t = tender(strikes=1)
    assert winner_of_a_round(t, 0.0) == "a"
    t.on_decline(Decline(sender="a", msg_id=nid(), order_id="o", round=t.round, robot="a", job_id="j", reason="no"),
                 0.1)
    only_a = {"a": LIVE["a"]}
    out = t.tick(1.0, only_a)
    assert [s.target for s in out if isinstance(s.msg, CallForBids)] == ["a"]
    t.on_answer(bid("a", t.round))
    assert [s for s in t.tick(1.0, only_a) if isinstance(s.msg, Award)] == []  # struck out: no award
    assert "j" in t.pool and t.phase == "idle" and not t.pending
