"""The feeder's unassignable rule: a job no robot of the fleet is capable of (formula (4)) is
reported as unassignable and never waited for.

The pure function, and the FleetClient's wave loop and allocation wait with its network
seams replaced (a FleetClient builds its Bus but opens no session until entered).
"""

from __future__ import annotations

import pytest

from tendernet.agent.runtime.feeder import FleetClient, Wave, unassignable_jobs
from tendernet.protocol.fleet import FleetConfig, RobotEntry
from tendernet.protocol.instance import Instance, Robot, Task
from tendernet.protocol.messages import Contracts, HeldContract, JobSpec, Order

FLEET = FleetConfig(name="f", robots=[
    RobotEntry(id="r1", start=(0, 0), capabilities={"move": 1, "load": 2}, listen="tcp/127.0.0.1:7001"),
    RobotEntry(id="r2", start=(1, 0), capabilities={"move": 1}, listen="tcp/127.0.0.1:7002"),
])
JOBS = [
    JobSpec(job_id="walk", at=(0, 1), requires={"move": 1}),
    JobSpec(job_id="fly", at=(1, 1), requires={"fly": 1}),  # nobody flies
    JobSpec(job_id="lift", at=(2, 1), requires={"move": 1, "load": 2}),  # r1 alone
    JobSpec(job_id="heavy", at=(3, 1), requires={"move": 1, "load": 3}),  # more than anyone's load
    JobSpec(job_id="any", at=(4, 1)),  # requires nothing: anyone
]


def test_jobs_no_robot_of_the_fleet_can_do_are_unassignable_in_order():
    assert unassignable_jobs(FLEET, JOBS) == ["fly", "heavy"]
    assert unassignable_jobs(FLEET, [j for j in JOBS if j.job_id in ("walk", "lift", "any")]) == []


def test_a_wave_reports_its_unassignable_jobs_by_name():
    order = Order(sender="feeder", msg_id="m", order_id="o1", jobs=JOBS)
    wave = Wave(0, order, {"walk", "lift", "any"}, ["fly", "heavy"])
    assert wave.describe() == ("order o1: 3 jobs allocated; "
                               "2 unassignable (no robot of the fleet is capable): fly, heavy")
    assert Wave(0, order, {"walk"}, []).describe("submitted") == "order o1: 1 jobs submitted"


def _client() -> FleetClient:
    client = FleetClient(FLEET)
    assert client.bus.session is None  # nothing of the network is opened here
    client.submit = lambda order: None  # type: ignore[method-assign]
    return client


def test_the_wave_loop_waits_only_for_the_jobs_some_robot_can_do():
    inst = Instance(name="i", robots=[Robot(id="r1", start=(0, 0))],
                    tasks=[Task(id=j.job_id, at=j.at, requires=dict(j.requires)) for j in JOBS])
    client = _client()
    waited: list[set[str]] = []

    def wait_allocated(order, timeout_s, expected=None, settled=True, resend_s=1.0):
        waited.append(set(expected))
        return {}

    client.wait_allocated = wait_allocated  # type: ignore[method-assign]
    (wave,) = client.submit_waves(inst)
    assert waited == [{"walk", "lift", "any"}]
    assert wave.expected == {"walk", "lift", "any"} and wave.unassignable == ["fly", "heavy"]
    assert [j.job_id for j in wave.order.jobs] == [j.job_id for j in JOBS]  # all of them are ordered


def test_an_order_is_allocated_without_its_unassignable_jobs():
    """wait_allocated's default expected set leaves them out: it returns at once, without waiting."""
    client = _client()
    held = {"walk": "r2", "lift": "r1", "any": "r2"}  # every job some robot can do, held once
    contracts = {r: Contracts(sender=r, msg_id="c", robot=r,
                              contracts=[HeldContract(order_id="o1", job=j, tenderer="r1")
                                         for j in JOBS if held.get(j.job_id) == r])
                 for r in ("r1", "r2")}
    client.contracts = lambda: contracts  # type: ignore[method-assign]

    def pump(timeout_s: float = 0.0) -> None:
        raise AssertionError("waited for a job nobody can do")

    client.pump = pump  # type: ignore[method-assign]
    order = Order(sender="feeder", msg_id="m", order_id="o1", jobs=JOBS)
    assert client.wait_allocated(order, timeout_s=60.0, settled=False) is contracts
    with pytest.raises(AssertionError, match="nobody can do"):  # the rule is what made it return
        client.wait_allocated(order, timeout_s=60.0, expected={j.job_id for j in JOBS}, settled=False)
