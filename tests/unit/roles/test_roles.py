"""The bidder and tenderer state machines, driven by hand (no network, a fake clock)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.ga import GAParams
from tendernet.agent.planning.route import route_cost
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.election import ranking, tenderer_of
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.protocol.fleet import TimingSettings
from tendernet.protocol.messages import (
    Award,
    Bid,
    CallForBids,
    Cancel,
    Capabilities,
    Confirm,
    Decline,
    HeldContract,
    JobSpec,
    NoBid,
    Order,
    Result,
    decode,
    encode,
)

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


def bidders_for(inst, seed=0):
    out = {}
    for k, r in enumerate(inst.robots):
        spec = RobotSpec(r.id, tuple(r.start), r.speed, dict(r.capabilities))
        out[r.id] = Bidder(spec, inst.metric, np.random.default_rng(seed + k), next_id=nid)
    return out


def caps_of(b: Bidder) -> Capabilities:
    return Capabilities(sender=b.robot.id, msg_id=nid(), robot=b.robot.id, capabilities=b.robot.capabilities,
                        speed=b.robot.speed, position=b.robot.start)


def jobs_of(inst) -> list[JobSpec]:
    return [JobSpec(job_id=t.id, kind=t.kind, at=tuple(t.at), requires=dict(t.requires)) for t in inst.tasks]


def negotiate(inst, drop=0.0, seed=0, kill=None, timing=None):
    """Drive one order through the roles; every message is encoded/decoded like on the wire."""
    rng = np.random.default_rng(seed)
    bidders = bidders_for(inst, seed)
    live = {r: caps_of(b) for r, b in bidders.items()}
    order = Order(sender="feeder", msg_id=nid(), order_id="o1", jobs=jobs_of(inst))
    tender = OrderTender(order=order, me="t", next_id=nid,
                         timing=timing or TimingSettings(bid_deadline_s=1, confirm_deadline_s=1, awards_per_round=1))
    now = 0.0
    for _ in range(5000):
        if tender.phase == "done":
            break
        if kill and tender.awards == kill[1] and kill[0] in live:
            del live[kill[0]]
            bidders.pop(kill[0])
            tender.on_robot_lost(kill[0], now)
        for item in tender.tick(now, live):
            dest, robot, msg = item.dest, item.target, item.msg
            if rng.random() < drop or dest != "inbox" or robot not in bidders:
                continue
            b = bidders[robot]
            msg = decode(encode(msg))
            if isinstance(msg, CallForBids):
                reply = b.on_cfp(msg)
                if rng.random() >= drop:
                    tender.on_answer(decode(encode(reply)))
            elif isinstance(msg, Award):
                reply = b.on_award(msg)
                if rng.random() >= drop and isinstance(reply, Confirm):
                    for sent in tender.on_confirm(reply, now):
                        if sent.dest == "inbox" and isinstance(sent.msg, Cancel):
                            bidders[sent.target].on_cancel(sent.msg)
                elif isinstance(reply, Decline):
                    tender.on_decline(reply, now)
            elif isinstance(msg, Cancel):
                b.on_cancel(msg)
        now += 0.25
    return tender, bidders


def plan_total(inst, bidders):
    total = 0.0
    for r in inst.robots:
        if r.id not in bidders:
            continue
        pts = np.array([r.start, *[h.job.at for h in bidders[r.id].held]])
        d = distance_matrix(pts, metric=inst.metric)
        total += route_cost(d, 0, np.arange(1, len(pts)))
    return total


def test_roles_reproduce_the_in_process_auction_on_fig10():
    inst = load_instance("paper-fig10")
    tender, bidders = negotiate(inst)
    held = [h.job.job_id for b in bidders.values() for h in b.held]
    assert sorted(held) == sorted(t.id for t in inst.tasks)
    assert tender.allocated() and len(tender.assigned) == 24
    assert plan_total(inst, bidders) <= 46.64 * 1.02


@pytest.mark.parametrize("seed", range(5))
def test_dropped_messages_still_award_every_task_exactly_once(seed):
    inst = load_instance("paper-fig10")
    tender, bidders = negotiate(inst, drop=0.2, seed=seed)
    held = [h.job.job_id for b in bidders.values() for h in b.held]
    assert sorted(held) == sorted(t.id for t in inst.tasks), "lost or duplicated"
    assert {tender.assigned[h.job.job_id] for b in bidders.values() for h in b.held} <= set(bidders)


def test_a_lost_contractor_s_jobs_are_tendered_again():
    inst = load_instance("paper-fig10")
    _tender, bidders = negotiate(inst, kill=("Robot2", 10))
    held = [h.job.job_id for b in bidders.values() for h in b.held]
    assert "Robot2" not in bidders
    assert sorted(held) == sorted(t.id for t in inst.tasks)


def test_capabilities_are_respected_on_sec41():
    inst = load_instance("paper-sec41")
    _, bidders = negotiate(inst)
    for rid, b in bidders.items():
        for h in b.held:
            assert h.job.kind != ("load" if rid.startswith("qiz") else "unload")


def test_bidder_answers_no_bid_when_incapable_and_declines_awards():
    b = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid)
    job = JobSpec(job_id="j", at=(1.0, 1.0), requires={"unloading": 1})
    cfp = CallForBids(sender="t", msg_id="c", order_id="o", round=1, tenderer="t", pool=[job])
    assert isinstance(b.on_cfp(cfp), NoBid)
    award = Award(sender="t", msg_id="a", order_id="o", round=1, robot="r", job=job)
    assert isinstance(b.on_award(award), Decline)
    assert b.held == []


def test_bidder_awards_are_idempotent_and_cancellable():
    b = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid)
    jobs = [JobSpec(job_id=f"j{k}", at=(float(k), 0.0), requires={"move": 1}) for k in (3, 1, 2)]
    cfp = CallForBids(sender="t", msg_id="c", order_id="o", round=1, tenderer="t", pool=jobs)
    bid = b.on_cfp(cfp)
    assert isinstance(bid, Bid) and bid.job_id == "j1"  # the cheapest insertion
    for k, job in enumerate(jobs):
        award = Award(sender="t", msg_id=f"a{k}", order_id="o", round=k + 1, robot="r", job=job)
        assert isinstance(b.on_award(award), Confirm)
        assert isinstance(b.on_award(award), Confirm)  # a repeated award changes nothing
    assert [h.job.job_id for h in b.held] == ["j1", "j2", "j3"]  # re-ordered, not appended
    assert b.on_cancel(Cancel(sender="t", msg_id="x", order_id="o", job_id="j2", robot="r"))
    assert [h.job.job_id for h in b.held] == ["j1", "j3"]
    assert not b.on_cancel(Cancel(sender="t", msg_id="y", order_id="o", job_id="j2", robot="r"))


def test_tenderer_closes_a_round_when_everyone_answered():
    order = Order(sender="f", msg_id="o", order_id="o", jobs=[JobSpec(job_id="j", at=(1.0, 0.0))])
    t = OrderTender(order=order, me="t", next_id=nid, timing=TimingSettings(bid_deadline_s=100))
    live = {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=1.0, position=(0.0, 0.0))
            for r in ("a", "b")}
    out = t.tick(0.0, live)
    assert sorted(s.target for s in out) == ["a", "b"] and t.phase == "collecting"
    t.on_answer(NoBid(sender="a", msg_id="n", order_id="o", round=1, robot="a"))
    assert t.tick(0.1, live) == [] and t.phase == "collecting"
    t.on_answer(Bid(sender="b", msg_id="b1", order_id="o", round=1, robot="b", job_id="j", bid=1.0, new_cost=1.0,
                    completion_s=1.0, current_s=0.0))
    t.on_answer(Bid(sender="b", msg_id="b2", order_id="o", round=0, robot="b", job_id="j", bid=0.0, new_cost=1.0,
                    completion_s=1.0, current_s=0.0))  # a stale round: ignored
    out = t.tick(0.2, live)  # long before the deadline
    assert [(s.dest, s.target, type(s.msg).__name__) for s in out] == [("inbox", "b", "Award")]
    assert t.on_confirm(Confirm(sender="b", msg_id="c1", order_id="o", round=1, robot="b", job_id="j"), 0.3) == []
    news = t.tick(0.3, live)  # the round is over: every bidder is told who won what
    assert [(s.dest, s.msg.awarded) for s in news] == [("news", {"j": "b"})] and t.allocated()
    assert t.on_confirm(Confirm(sender="b", msg_id="c1", order_id="o", round=1, robot="b", job_id="j"), 0.3) == []
    late = t.on_confirm(Confirm(sender="a", msg_id="c2", order_id="o", round=1, robot="a", job_id="j"), 0.4)
    assert isinstance(late[0].msg, Cancel)  # a late confirmation never makes a second holder
    cu = t.on_result(Result(sender="b", msg_id="r", robot="b", order_id="o", job_id="j", completed=True))
    assert cu[0].msg.credit == 7.0  # (7): 5 + xi


def test_unassignable_jobs_are_dropped_and_reported():
    order = Order(sender="f", msg_id="o", order_id="o", jobs=[JobSpec(job_id="j", at=(1.0, 0.0), requires={"fly": 1})])
    t = OrderTender(order=order, me="t", next_id=nid)
    live = {"a": Capabilities(sender="a", msg_id="c", robot="a", capabilities={"move": 1}, speed=1.0,
                              position=(0.0, 0.0))}
    assert t.tick(0.0, live) == []
    assert t.unassignable == ["j"] and t.phase == "done"


def test_rendezvous_election_is_stable_and_total():
    live = [f"r{k}" for k in range(10)]
    first = tenderer_of("order-1", live)
    assert first == tenderer_of("order-1", reversed(live))
    rest = [r for r in live if r != first]
    assert tenderer_of("order-1", rest) == ranking("order-1", live)[1]  # take-over by the next
    chosen = {tenderer_of(f"o{k}", live) for k in range(200)}
    assert len(chosen) >= 8  # orders spread over the fleet
    assert tenderer_of("x", []) is None


def test_state_in_flight_does_not_strip_a_confirmed_transfer():
    """A state published before the tenderer saw a transfer's confirmation must not make
    the new holder drop the job (else, after the old holder's cancel, nobody holds it)."""
    from tendernet.protocol.messages import OrderState

    b = Bidder(RobotSpec("b", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid)
    job = JobSpec(job_id="j", at=(1.0, 0.0))
    b.on_award(Award(sender="t", msg_id="a", order_id="o", round=3, robot="b", job=job))
    stale = OrderState(sender="t", msg_id="s", order_id="o", tenderer="t", assigned={"j": "a"}, pool=[],
                       pending={"j": "b"})
    assert not b.on_state(stale) and b.holds("o", "j")
    settled = OrderState(sender="t", msg_id="s2", order_id="o", tenderer="t", assigned={"j": "a"}, pool=[])
    assert b.on_state(settled) and not b.holds("o", "j")  # given to someone else: let go


def test_tenderer_transfers_keep_one_holder():
    order = Order(sender="f", msg_id="o", order_id="o", jobs=[JobSpec(job_id="j", at=(1.0, 0.0))])
    t = OrderTender(order=order, me="t", next_id=nid, pool={}, assigned={"j": "a"})
    live = {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={}, speed=1.0, position=(0.0, 0.0))
            for r in ("a", "b")}
    assert t.wants_improvement()
    t.start_transfers([("j", "a", "b")], 0.0)
    out = t.tick(0.0, live)
    assert [(s.target, type(s.msg).__name__) for s in out] == [("b", "Award")]
    assert t.state().pending == {"j": "b"} and not t.settled()
    out = t.on_confirm(Confirm(sender="b", msg_id="c", order_id="o", round=0, robot="b", job_id="j"), 0.1)
    assert ("inbox", "a") in [(s.dest, s.target) for s in out]  # the old holder is told to let go
    assert t.assigned == {"j": "b"}
    t.tick(0.2, live)
    assert t.settled()


def _bidder_with_list(**kw) -> Bidder:
    rng = np.random.default_rng(3)
    b = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid, **kw)
    b.held = [HeldContract(order_id="o0", job=JobSpec(job_id=f"h{k}", at=tuple(rng.random(2) * 10),
                                                      requires={"move": 1}), tenderer="t") for k in range(6)]
    return b


def _pool_jobs() -> list[JobSpec]:
    rng = np.random.default_rng(4)
    return [JobSpec(job_id=f"p{k}", at=tuple(rng.random(2) * 10), requires={"move": 1}) for k in range(10)]


def test_bidder_pricing_budget_spent_prices_every_task_at_its_insertion():
    spent = _bidder_with_list(pricing_budget_s=0.0, clock=lambda: 7.0)  # deadline = now: no time for the GA
    insertion_only = _bidder_with_list(ga=GAParams(generations=0))
    unlimited = _bidder_with_list()
    priced = {name: b._price("o", _pool_jobs()).priced for name, b in
              (("spent", spent), ("insertion", insertion_only), ("unlimited", unlimited))}
    assert priced["spent"].tasks.size == 10
    assert (priced["spent"].new_costs == priced["insertion"].new_costs).all()
    assert (priced["spent"].bids == priced["insertion"].bids).all()
    # without a budget the GA re-orders the top-k lists and finds cheaper ones
    assert (priced["unlimited"].new_costs < priced["insertion"].new_costs - 1e-9).any()


def test_bidder_pricing_budget_ample_changes_nothing():
    roomy = _bidder_with_list(pricing_budget_s=1e9)
    plain = _bidder_with_list()
    a, b = roomy._price("o", _pool_jobs()).priced, plain._price("o", _pool_jobs()).priced
    assert (a.new_costs == b.new_costs).all() and (a.orders == b.orders).all()


@pytest.mark.parametrize(("bad", "message"), [
    (dict(bid_deadline_s=0.0), r"bid_deadline_s <= 0 not understood \(0.0\)\."),
    (dict(confirm_deadline_s=-1.0), r"confirm_deadline_s <= 0 not understood \(-1.0\)\."),
    (dict(retry_idle_s=0.0), r"retry_idle_s <= 0 not understood \(0.0\)\."),
    (dict(award_retries=0), r"award_retries < 1 not understood \(0\)\."),
    (dict(strikes=0), r"strikes < 1 not understood \(0\)\."),
])
def test_bad_timing_names_itself(bad, message):
    with pytest.raises(ValueError, match=message):
        TimingSettings(**bad)
