"""Several awards per round (TimingSettings.awards_per_round, AuctionParams.awards_per_round).

A round awards every non-conflicting bid in score order (17), each award with its own
confirm deadline, retries, strikes and cancel; the next round opens once all of them
are settled.  1 is the paper's protocol: one award per round.
"""

from __future__ import annotations

import numpy as np
import pytest

from tendernet.agent.catalog import load_instance, random_instance
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.agent.planning.auction import AuctionParams, score_bids, select_awards
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.protocol.fleet import TimingSettings
from tendernet.protocol.messages import (
    Award,
    Awarded,
    Bid,
    CallForBids,
    Cancel,
    Capabilities,
    Confirm,
    Decline,
    JobSpec,
    NoBid,
    Order,
)
from tests.unit.roles.test_roles import negotiate, nid

JOBS = [JobSpec(job_id=f"j{k}", at=(float(k), 0.0)) for k in range(6)]
ORDER = Order(sender="f", msg_id="o", order_id="o", jobs=JOBS)
ROBOTS = ("a", "b", "c", "d")


def caps(*robots: str) -> dict[str, Capabilities]:
    return {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=1.0, position=(0.0, 0.0))
            for r in robots}


def bid(robot: str, job: str, price: float, rnd: int = 1, completion: float = 1.0) -> Bid:
    return Bid(sender=robot, msg_id=nid(), order_id="o", round=rnd, robot=robot, job_id=job, bid=price,
               new_cost=price, completion_s=completion, current_s=0.0)


def confirm(robot: str, job: str, rnd: int = 1) -> Confirm:
    return Confirm(sender=robot, msg_id=nid(), order_id="o", round=rnd, robot=robot, job_id=job)


def awards(out) -> list[tuple[str, str]]:
    return sorted((s.target, s.msg.job.job_id) for s in out if isinstance(s.msg, Award))


def round_with(k: int, answers: list[Bid | NoBid], live=ROBOTS) -> tuple[OrderTender, list]:
    t = OrderTender(order=ORDER, me="t", next_id=nid,
                    timing=TimingSettings(bid_deadline_s=100, confirm_deadline_s=0.5, award_retries=2,
                                          awards_per_round=k))
    t.tick(0.0, caps(*live))
    for a in answers:
        t.on_answer(a)
    return t, t.tick(0.1, caps(*live))


FOUR_BIDS = [bid("a", "j0", 1.0), bid("b", "j1", 2.0), bid("c", "j2", 3.0), bid("d", "j3", 4.0)]


# --- the pure selection ---------------------------------------------------------------------


def test_select_awards_takes_distinct_jobs_in_score_order_up_to_the_limit():
    params = AuctionParams(awards_per_round=3)
    jobs = ["x", "x", "y", "z", "w"]
    prices = np.array([1.0, 0.5, 3.0, 2.0, 4.0])
    times = np.zeros(5)
    assert select_awards(jobs, prices, times, 0.0, params) == [1, 3, 2]  # "x" once, to its best bid
    assert select_awards(jobs, prices, times, 0.0, params, limit=1) == [1]
    assert select_awards(jobs, prices, times, 0.0, AuctionParams()) == [1]  # the paper's: one per round
    assert select_awards(jobs, prices, times, 0.0, params, limit=10) == [1, 3, 2, 4]


def test_select_awards_counts_each_award_into_the_fleet_makespan_of_the_next():
    """(16): after the first award the fleet makespan is its completion time, so a later bid
    that finishes before it has no increment any more (as in the next round of the paper's
    protocol); scored once against the old makespan, the order would differ."""
    params = AuctionParams(awards_per_round=3)
    prices, times = np.array([0.0, 3.2, 0.5]), np.array([3.0, 0.0, 3.0])
    static = np.argsort(score_bids(prices, times, 0.0, params), kind="stable").tolist()
    assert static == [0, 1, 2]  # scores 1.5, 1.6, 1.75 against a fleet makespan of 0
    # once p finishes at 3, r's increment is 0: r scores 0.25, q still 1.6
    assert select_awards(["p", "q", "r"], prices, times, 0.0, params) == [0, 2, 1]


# --- the tenderer's round -------------------------------------------------------------------


def test_one_round_awards_every_distinct_job_and_waits_for_all_confirmations():
    t, out = round_with(4, FOUR_BIDS)
    assert awards(out) == [("a", "j0"), ("b", "j1"), ("c", "j2"), ("d", "j3")]
    assert t.state().pending == {"j0": "a", "j1": "b", "j2": "c", "j3": "d"} and t.phase == "awarding"
    for robot, job in (("a", "j0"), ("b", "j1"), ("c", "j2")):
        assert t.on_confirm(confirm(robot, job), 0.2) == []  # the news waits for the round's end
        assert t.assigned[job] == robot and job not in t.pool
    assert t.phase == "awarding" and t.tick(0.25, caps(*ROBOTS)) == []  # d's confirmation is still due
    assert t.on_confirm(confirm("d", "j3"), 0.3) == []
    out = t.tick(0.3, caps(*ROBOTS))  # all settled: one notice of the round to all, then the next round
    news = [s for s in out if isinstance(s.msg, Awarded)]
    assert [(s.dest, s.target) for s in news] == [("news", "o")]
    assert news[0].msg.awarded == {"j0": "a", "j1": "b", "j2": "c", "j3": "d"} and news[0].msg.round == 1
    cfp = [s.msg for s in out if isinstance(s.msg, CallForBids)]
    assert t.round == 2 and sorted(j.job_id for j in cfp[0].pool) == ["j4", "j5"]
    assert not [s for s in t.tick(0.35, caps(*ROBOTS)) if isinstance(s.msg, Awarded)]  # told once
    assert t.awards == 4 and len(t.latencies) == 4


def test_awards_per_round_1_is_the_paper_s_one_award_per_round():
    t, out = round_with(1, FOUR_BIDS)
    assert awards(out) == [("a", "j0")]
    t.on_confirm(confirm("a", "j0"), 0.2)
    t.tick(0.2, caps(*ROBOTS))
    assert t.round == 2 and "j1" in t.pool


def test_two_bids_on_one_job_award_it_once_to_the_better_score():
    _t, out = round_with(4, [bid("a", "j0", 3.0), bid("b", "j0", 1.0), bid("c", "j2", 2.0),
                            NoBid(sender="d", msg_id="n", order_id="o", round=1, robot="d")])
    assert awards(out) == [("b", "j0"), ("c", "j2")]  # a waits for the next round (its price is stale)


def test_each_award_has_its_own_deadline_retries_and_cancel():
    t, _ = round_with(3, [*FOUR_BIDS[:3], NoBid(sender="d", msg_id="n", order_id="o", round=1, robot="d")])
    t.on_confirm(confirm("a", "j0"), 0.2)
    out = t.tick(0.7, caps(*ROBOTS))  # b and c silent past the confirm deadline: sent again, only theirs
    assert awards(out) == [("b", "j1"), ("c", "j2")]
    t.on_confirm(confirm("b", "j1"), 0.8)
    out = t.tick(1.3, caps(*ROBOTS))  # c still silent after its last try: given up
    assert [(s.target, type(s.msg).__name__, s.msg.job_id) for s in out if isinstance(s.msg, Cancel)] \
        == [("c", "Cancel", "j2")]
    assert t.strikes[("j2", "c")] == 1 and "j2" in t.pool and "j2" not in t.assigned
    assert t.assigned == {"j0": "a", "j1": "b"} and not t.pending
    assert any(isinstance(s.msg, CallForBids) for s in out)  # and the next round opened
    late = t.on_confirm(confirm("c", "j2"), 1.4)
    assert [type(s.msg).__name__ for s in late] == ["Cancel"]  # a late confirmation makes no holder


def test_a_decline_or_a_lost_winner_settles_only_its_own_award():
    t, _ = round_with(3, [*FOUR_BIDS[:3], NoBid(sender="d", msg_id="n", order_id="o", round=1, robot="d")])
    t.on_decline(Decline(sender="b", msg_id=nid(), order_id="o", round=1, robot="b", job_id="j1", reason="no"), 0.2)
    assert t.strikes[("j1", "b")] == 1 and "j1" in t.pool and t.phase == "awarding"
    t.on_robot_lost("c", 0.3)
    assert t.state().pending == {"j0": "a"} and t.phase == "awarding" and "j2" in t.pool
    assert t.may_report("a", "j0") and not t.may_report("c", "j2")
    t.on_confirm(confirm("a", "j0"), 0.4)
    assert t.phase == "idle" and t.assigned == {"j0": "a"} and not t.allocated()


def test_an_audit_leaves_every_award_in_flight_alone():
    from tendernet.protocol.messages import Contracts

    t, _ = round_with(4, FOUR_BIDS)
    silent = {r: Contracts(sender=r, msg_id=nid(), robot=r, contracts=[]) for r in ROBOTS}
    for now in (1.0, 2.0):
        assert t.reconcile(silent, now) == []
    assert t.repairs == 0 and len(t.pending) == 4


# --- whole negotiations -----------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(4))
def test_several_awards_per_round_with_dropped_messages_award_every_task_exactly_once(seed):
    inst = load_instance("paper-fig10")
    tender, bidders = negotiate(inst, drop=0.2, seed=seed, timing=TimingSettings(bid_deadline_s=1, confirm_deadline_s=1,
                                                                         awards_per_round=3))
    held = [h.job.job_id for b in bidders.values() for h in b.held]
    assert sorted(held) == sorted(t.id for t in inst.tasks), "lost or duplicated"
    assert tender.allocated() and tender.assigned == {h.job.job_id: r for r, b in bidders.items() for h in b.held}


def test_several_awards_per_round_take_fewer_rounds_than_tasks():
    inst = load_instance("paper-fig10")
    one, _ = negotiate(inst)
    three, bidders = negotiate(inst, timing=TimingSettings(bid_deadline_s=1, confirm_deadline_s=1, awards_per_round=3))
    assert one.round == 24 and three.round < 20
    assert sorted(h.job.job_id for b in bidders.values() for h in b.held) == sorted(t.id for t in inst.tasks)


def test_the_in_process_auction_models_several_awards_per_round():
    inst = random_instance(3, 30, 2)
    plans = {k: plan_instance(inst, "aga-cnp", 2, PlanOptions(paper_only=True, price_top_k=8,
                                                              auction=AuctionParams(awards_per_round=k)))
             for k in (1, 3)}
    assert plans[1][1].rounds == 30 and plans[3][1].rounds < 30
    for plan, _, _ in plans.values():
        assert sorted(t for r in plan.routes.values() for t in r) == sorted(t.id for t in inst.tasks)
