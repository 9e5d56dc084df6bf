"""Transfers carry the lists the improvement step planned (issue 10: the runtime's plan is
the one searched, not re-insertions of it), and insertion-priced lists are tidied off the
auction's path."""

from __future__ import annotations

import numpy as np

from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.protocol.messages import Award, Cancel, Capabilities, Confirm, HeldContract, JobSpec, Order
from tests.unit.roles.test_roles import nid

JOBS = [JobSpec(job_id=f"j{k}", at=(float(k), float(k % 3))) for k in range(6)]
ORDER = Order(sender="f", msg_id="o", order_id="o", jobs=JOBS)


def bidder(held: list[str], executing: int = 0, **kw) -> Bidder:
    b = Bidder(RobotSpec("r1", (0.0, 0.0), 1.0, {}), "euclidean", np.random.default_rng(0), next_id=nid, **kw)
    by_id = {j.job_id: j for j in JOBS}
    b.held = [HeldContract(order_id="o", job=by_id[j], tenderer="t") for j in held]
    b.executing = executing
    return b


def ids(b: Bidder) -> list[str]:
    return [h.job.job_id for h in b.held]


def award(job: str, planned: list[str]) -> Award:
    return Award(sender="t", msg_id=nid(), order_id="o", round=0, robot="r1", job=JOBS[int(job[1])], planned=planned)


def test_a_transfer_s_new_holder_takes_the_planned_order_not_its_own_insertion():
    b = bidder(["j0", "j1", "j2"])
    b.on_award(award("j5", ["j2", "j5", "j0", "j1"]))
    assert ids(b) == ["j2", "j5", "j0", "j1"]


def test_a_transfer_s_giver_keeps_what_is_left_in_the_planned_order():
    b = bidder(["j0", "j1", "j2", "j3", "j4"])
    b.on_cancel(Cancel(sender="t", msg_id=nid(), order_id="o", job_id="j1", robot="r1",
                       planned=["j4", "j0", "j3", "j2"]))
    assert ids(b) == ["j4", "j0", "j3", "j2"]


def test_jobs_the_plan_does_not_name_and_the_executing_head_keep_their_places():
    b = bidder(["j0", "j1", "j2", "j3"], executing=1)
    # j0 runs; j2 is still to be transferred away (not in this robot's plan); a stranger and a repeat
    b.on_award(award("j5", ["j5", "j3", "j0", "nobody", "j3", "j1"]))
    assert ids(b)[0] == "j0" and ids(b).index("j2") in (2, 3)
    planned = [j for j in ids(b) if j != "j2"]
    assert planned == ["j0", "j5", "j3", "j1"]


def test_an_insertion_priced_award_is_tidied_once_quiet_and_not_on_the_round_s_path():
    far = [JobSpec(job_id=f"x{k}", at=p) for k, p in enumerate([(10.0, 0.0), (0.0, 10.0), (10.0, 10.0),
                                                               (5.0, 0.0), (0.0, 5.0), (5.0, 10.0)])]
    b = Bidder(RobotSpec("r1", (0.0, 0.0), 1.0, {}), "euclidean", np.random.default_rng(0), next_id=nid,
               pricing_budget_s=0.0)
    # a list in a poor order, as insertions in a changing auction can leave it
    b.held = [HeldContract(order_id="o", job=far[k], tenderer="t") for k in (2, 3, 1, 0, 5)]
    cost_before = b.current_cost()
    job = far[4]
    from tendernet.protocol.messages import CallForBids
    b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id="o", round=0, tenderer="t", pool=[job]))
    b.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=0, robot="r1", job=job), now=10.0)
    assert b.untidy_at == 10.0
    adopted = ids(b)
    assert not b.tidy_if_quiet(10.2, 0.5) and ids(b) == adopted  # the auction may still be on
    assert b.tidy_if_quiet(10.6, 0.5) and b.untidy_at is None
    assert b.current_cost() < cost_before - 1.0 and sorted(ids(b)) == sorted(adopted)


def test_the_tenderer_tells_each_transfer_the_planned_lists_of_both_robots():
    caps = {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=1.0, position=(0.0, 0.0))
            for r in ("a", "b")}
    t = OrderTender(order=ORDER, me="a", next_id=nid, pool={},
                    assigned={"j0": "a", "j1": "a", "j2": "a", "j3": "b"})
    plan = {"a": ["j2", "j0"], "b": ["j1", "j3"]}
    t.start_transfers([("j1", "a", "b")], 0.0, plan)
    out = t.tick(0.0, caps)
    sent = [s.msg for s in out if isinstance(s.msg, Award)]
    assert [(m.job.job_id, m.robot, m.planned) for m in sent] == [("j1", "b", ["j1", "j3"])]
    replies = t.on_confirm(Confirm(sender="b", msg_id=nid(), order_id="o", round=0, robot="b", job_id="j1"), 0.1)
    cancels = [s.msg for s in replies if isinstance(s.msg, Cancel)]
    assert [(c.job_id, c.robot, c.planned) for c in cancels] == [("j1", "a", ["j2", "j0"])]


def test_the_quiet_that_tidies_counts_from_the_last_award_not_the_first():
    """A tidy mid-auction would re-price the robot's pools on the round's path."""
    spots = [JobSpec(job_id=f"y{k}", at=(float(3 * k), float(k % 2))) for k in range(4)]
    b = Bidder(RobotSpec("r1", (0.0, 0.0), 1.0, {}), "euclidean", np.random.default_rng(0), next_id=nid,
               pricing_budget_s=0.0)
    from tendernet.protocol.messages import CallForBids
    for k, at in ((0, 10.0), (1, 10.4)):
        b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id="o", round=k, tenderer="t", pool=spots[k:]))
        b.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=k, robot="r1", job=spots[k]), now=at)
    assert b.untidy_at == 10.4
    assert not b.tidy_if_quiet(10.6, 0.5)  # 0.6 s after the first award, 0.2 s after the last
