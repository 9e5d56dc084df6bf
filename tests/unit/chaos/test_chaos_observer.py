"""The observer's invariant on synthetic contract sets (no fleet, no Zenoh)."""

from __future__ import annotations

import pytest

from tendernet.agent.chaos.observer import Verdict, capable, check, unassignable
from tendernet.protocol.fleet import FleetConfig, RobotEntry
from tendernet.protocol.messages import Contracts, HeldContract, JobSpec

FLEET = FleetConfig(name="f", robots=[
    RobotEntry(id="r1", start=(0, 0), capabilities={"move": 1, "load": 1}, listen="tcp/127.0.0.1:7001"),
    RobotEntry(id="r2", start=(1, 0), capabilities={"move": 1}, listen="tcp/127.0.0.1:7002"),
    RobotEntry(id="r3", start=(2, 0), capabilities={"move": 1}, listen="tcp/127.0.0.1:7003"),
])
JOBS = [JobSpec(job_id="a", at=(0, 1)), JobSpec(job_id="b", at=(1, 1)),
        JobSpec(job_id="c", at=(2, 1), kind="load", requires={"move": 1, "load": 1})]
ORDERS = {"o1": JOBS}
LIVE = {"r1", "r2", "r3"}
_n = iter(range(10**6))


def answer(robot: str, *jobs: str, done: tuple[str, ...] = (), order: str = "o1") -> Contracts:
    spec = {j.job_id: j for j in JOBS}
    held = [HeldContract(order_id=order, job=spec.get(j, JobSpec(job_id=j, at=(9, 9))), tenderer="r1", done=j in done)
            for j in (*done, *jobs)]
    return Contracts(sender=robot, msg_id=f"{robot}.{next(_n)}", robot=robot, contracts=held)


def kinds(v: Verdict) -> dict[str, int]:
    return dict(v.violations)


def test_every_job_held_once_holds():
    v = check(ORDERS, [answer("r1", "c"), answer("r2", "a"), answer("r3", "b")], LIVE, FLEET)
    assert v.ok and v.expected == 3 and v.held_once == 3
    assert v.summary() == "ok: 3/3 jobs held once"


def test_a_job_held_by_nobody_is_lost_and_a_dead_robot_holds_nothing():
    v = check(ORDERS, [answer("r1", "c"), answer("r2", "a"), answer("r3", "b")], LIVE - {"r3"}, FLEET)
    assert kinds(v) == {"lost": 1} and v.held_once == 2
    assert v.examples == ["lost: o1/b held by nobody"]
    assert "lost=1" in v.summary()


def test_a_job_held_by_two_robots_is_duplicated():
    v = check(ORDERS, [answer("r1", "c", "a"), answer("r2", "a"), answer("r3", "b")], LIVE, FLEET)
    assert kinds(v) == {"duplicated": 1}
    assert v.examples == ["duplicated: o1/a held by r1+r2"]


def test_two_processes_answering_for_one_id_are_two_holders():
    v = check(ORDERS, [answer("r1", "c"), answer("r2", "a", "b"), answer("r2", "a", "b"), answer("r3")], LIVE, FLEET)
    assert kinds(v) == {"identity": 1, "duplicated": 2}


def test_completed_once_holds_twice_or_with_a_holder_does_not():
    assert check(ORDERS, [answer("r1", "c"), answer("r2", done=("a",)), answer("r3", "b")], LIVE, FLEET).ok
    v = check(ORDERS, [answer("r1", "c", done=("a",)), answer("r2", done=("a",)), answer("r3", "b")], LIVE, FLEET)
    assert kinds(v) == {"done-twice": 1}
    v = check(ORDERS, [answer("r1", "c"), answer("r2", done=("a",)), answer("r3", "a", "b")], LIVE, FLEET)
    assert kinds(v) == {"done+held": 1}


def test_a_robot_holding_a_job_it_is_not_capable_of():
    v = check(ORDERS, [answer("r1"), answer("r2", "a", "c"), answer("r3", "b")], LIVE, FLEET)
    assert kinds(v) == {"incapable": 1}
    assert "lacks" in v.examples[0]


def test_a_job_the_order_does_not_have_is_stray_and_other_orders_are_not_looked_at():
    v = check(ORDERS, [answer("r1", "c", "zz"), answer("r2", "a"), answer("r3", "b"),
                       answer("r3", "a", order="other")], LIVE | {"r4"}, FLEET)
    assert kinds(v) == {"stray": 1, "identity": 1}  # r3 answered twice; the other order's "a" is ignored


def test_an_unassignable_job_is_not_expected():
    nobody = JobSpec(job_id="x", at=(0, 0), kind="weld", requires={"weld": 1})
    orders = {"o1": [*JOBS, nobody]}
    assert unassignable(FLEET, orders["o1"]) == {"x"}
    v = check(orders, [answer("r1", "c"), answer("r2", "a"), answer("r3", "b")], LIVE, FLEET)
    assert v.ok and v.expected == 3
    v = check(ORDERS, [answer("r2", "a"), answer("r3", "b")], LIVE, FLEET, {"o1": {"c"}})
    assert v.ok and v.expected == 2  # told c is unassignable: not waited for
    v = check(ORDERS, [answer("r2", "a"), answer("r3", "b")], LIVE, FLEET, {"o1": set()})
    assert kinds(v) == {"lost": 1}  # told nothing is, and r1 (live, capable) could hold c


@pytest.mark.parametrize("caps, req, ok", [
    ({"move": 1}, {"move": 1}, True), ({"move": 1}, {"move": 2}, False), ({}, {"load": 1}, False), ({}, {}, True),
])
def test_capability_is_formula_4(caps, req, ok):
    assert capable(caps, req) is ok


def test_examples_are_bounded():
    many = [JobSpec(job_id=f"j{k}", at=(0, 0)) for k in range(40)]
    v = check({"o1": many}, [], LIVE, FLEET)
    assert v.violations["lost"] == 40 and len(v.examples) == 12


def test_a_job_only_a_dead_robot_could_do_is_stranded_not_lost():
    v = check(ORDERS, [answer("r2", "a"), answer("r3", "b")], LIVE - {"r1"}, FLEET)
    assert v.ok and v.good and v.expected == 2 and v.stranded == 1
    assert "only dead robots could do" in v.summary()
    v = check(ORDERS, [answer("r2", "a", "c"), answer("r3", "b")], LIVE - {"r1"}, FLEET)
    assert dict(v.violations) == {"incapable": 1}  # held by an incapable robot is still wrong


def test_a_fleet_that_is_all_down_is_not_good():
    v = check(ORDERS, [], set(), FLEET)
    assert v.ok and not v.good and v.expected == 0
