"""The improvement step's transfers, several in flight at once (issue 10: time to settle)."""

from __future__ import annotations

import itertools

from tendernet.agent.roles.tenderer import OrderTender
from tendernet.protocol.fleet import TimingSettings
from tendernet.protocol.messages import Award, Awarded, Cancel, Capabilities, Confirm, JobSpec, Order

_ids = itertools.count()
JOBS = [JobSpec(job_id=f"j{k}", at=(float(k), 0.0)) for k in range(8)]
ORDER = Order(sender="f", msg_id="o", order_id="o", jobs=JOBS)
ROBOTS = [f"r{k}" for k in range(8)]


def nid() -> str:
    return f"m{next(_ids)}"


def live() -> dict[str, Capabilities]:
    return {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=1.0, position=(0.0, 0.0))
            for r in ROBOTS}


def tender(**timing) -> OrderTender:
    # j0..j3 held by r0..r3; j4..j7 by r0..r3 too
    t = OrderTender(order=ORDER, me="r0", next_id=nid, pool={}, timing=TimingSettings(**timing),
                    assigned={f"j{k}": f"r{k % 4}" for k in range(8)})
    return t


def awards(out) -> list[tuple[str, str]]:
    return [(s.msg.job.job_id, s.target) for s in out if isinstance(s.msg, Award)]


def confirm(t: OrderTender, job: str, robot: str, now: float):
    return t.on_confirm(Confirm(sender=robot, msg_id=nid(), order_id="o", round=0, robot=robot, job_id=job), now)


def test_transfers_between_distinct_robots_are_awarded_together_and_settle_in_one_exchange():
    t = tender()
    t.start_transfers([("j0", "r0", "r4"), ("j1", "r1", "r5"), ("j2", "r2", "r6"), ("j3", "r3", "r7")], 0.0)
    out = t.tick(0.0, live())
    assert awards(out) == [("j0", "r4"), ("j1", "r5"), ("j2", "r6"), ("j3", "r7")]
    assert t.state().pending == {"j0": "r4", "j1": "r5", "j2": "r6", "j3": "r7"} and not t.settled()
    for job, new in awards(out):
        replies = confirm(t, job, new, 0.01)
        assert [(type(s.msg), s.target) for s in replies] == [(Cancel, f"r{int(job[1]) % 4}"), (Awarded, "o")]
    t.tick(0.02, live())
    assert t.settled() and t.assigned["j0"] == "r4" and t.assigned["j3"] == "r7"


def test_a_robot_is_in_one_transfer_at_a_time_and_the_bound_holds():
    t = tender(parallel_transfers=2)
    t.start_transfers([("j0", "r0", "r4"), ("j4", "r0", "r5"), ("j1", "r1", "r4"), ("j2", "r2", "r6"),
                       ("j3", "r3", "r7")], 0.0)
    first = awards(t.tick(0.0, live()))
    assert first == [("j0", "r4"), ("j2", "r6")]  # j4 waits for r0, j1 for r4; then the bound
    confirm(t, "j0", "r4", 0.01)
    second = awards(t.tick(0.02, live()))
    assert second == [("j4", "r5")]  # r0 is free again: j4; j1 waits for a slot (the bound), then j3
    confirm(t, "j2", "r6", 0.03)
    confirm(t, "j4", "r5", 0.03)
    assert awards(t.tick(0.04, live())) == [("j1", "r4"), ("j3", "r7")]


def test_a_silent_new_holder_of_one_transfer_does_not_hold_up_the_others():
    t = tender(confirm_deadline_s=0.5, award_retries=2)
    t.start_transfers([("j0", "r0", "r4"), ("j1", "r1", "r5")], 0.0)
    t.tick(0.0, live())
    confirm(t, "j1", "r5", 0.1)
    assert t.assigned["j1"] == "r5"
    sent = []
    for k in range(1, 10):
        sent += t.tick(k * 0.3, live())
    assert [(type(s.msg).__name__, s.target) for s in sent] == [("Award", "r4"), ("Cancel", "r4")]
    assert t.assigned["j0"] == "r0" and t.settled()
