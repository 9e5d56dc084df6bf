"""`tendernet negotiate` and fleets of agent processes, over real Zenoh sessions."""

from __future__ import annotations

import json
import re
import subprocess
import sys
import time

import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.agent.roles.election import tenderer_of
from tendernet.agent.runtime.feeder import holders, jobs_of
from tendernet.protocol import keys
from tendernet.protocol.instance import decode_plan
from tests.integration.conftest import wait_until

pytestmark = pytest.mark.slow


def test_negotiate_fig10_matches_the_in_process_plan():
    inst = load_instance("paper-fig10")
    res = subprocess.run([sys.executable, "-m", "tendernet.agent", "negotiate", "paper-fig10", "--json"],
                         capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr
    plan = decode_plan(res.stdout.encode(), inst)  # each task exactly once
    assert plan.method == "runtime-aga-cnp"
    in_process = min(plan_instance(inst, "aga-cnp", s, PlanOptions(paper_only=True))[0].total_distance
                     for s in range(3))
    assert plan.total_distance <= in_process * 1.02


def test_sec41_respects_capabilities_over_the_wire():
    inst = load_instance("paper-sec41")
    res = subprocess.run([sys.executable, "-m", "tendernet.agent", "negotiate", "paper-sec41", "--json"],
                         capture_output=True, text=True, timeout=180)
    assert res.returncode == 0, res.stderr
    plan = json.loads(res.stdout)
    kinds = {t.id: t.kind for t in inst.tasks}
    for rid, route in plan["routes"].items():
        for tid in route:
            assert kinds[tid] != ("load" if rid.startswith("qiz") else "unload"), (rid, tid)
    assert sorted(t for r in plan["routes"].values() for t in r) == sorted(kinds)


def _allocate(client, fleet, inst, order_id="wave0"):
    order = client.order(order_id, jobs_of(inst, 0))
    return order, client.wait_allocated(order, 60.0)


def _wait_single_holders(client, expected: set[str], alive: set[str], timeout_s: float = 40.0):
    """Every live robot answers, none of the dead, and every job has exactly one holder."""
    last = {}

    def single():
        contracts = client.contracts()
        last["held"] = held = holders(contracts, "wave0")
        return held if set(contracts) == alive and all(len(held.get(j, [])) == 1 for j in expected) else None

    try:
        return wait_until(single, timeout_s, "not every job held exactly once by the live robots", poll_s=0.2)
    except AssertionError as exc:
        raise AssertionError(f"{exc}: {last.get('held')}") from None


@pytest.mark.parametrize("victim_role", ["contractor", "tenderer"])
def test_sigkill_reassigns_the_victim_s_jobs(running_fleet, victim_role):
    inst = load_instance("paper-fig11")  # 4 robots
    fleet, obs = running_fleet(inst)
    everyone = {r.id for r in inst.robots}
    tenderer = tenderer_of("wave0", everyone)
    _, contracts = _allocate(obs, fleet, inst)
    if victim_role == "tenderer":
        victim = tenderer
    else:
        victim = max((r for r in contracts if r != tenderer), key=lambda r: len(contracts[r].contracts))
    victim_jobs = [h.job.job_id for h in contracts[victim].contracts]
    assert victim_jobs, "the victim should hold jobs for the test to mean anything"
    fleet.kill(victim)
    alive = everyone - {victim}
    held = _wait_single_holders(obs, {j.job_id for j in jobs_of(inst, 0)}, alive)
    assert all(held[j][0] in alive for j in victim_jobs)
    assert not fleet.dead().keys() - {victim}


def test_garbage_on_the_wire_does_not_crash_an_agent(running_fleet):
    inst = load_instance("paper-fig10")
    fleet, obs = running_fleet(inst)
    f = fleet.config.name
    for k in range(50):  # hostile and garbled messages on every key the agents listen to
        for key in (keys.inbox(f, "x", "Robot1"), keys.order(f, "x", "bad"), keys.news(f, "x", "x"),
                    keys.inbox(f, "Robot2", "Robot1"), keys.caps(f, "Robot2")):
            obs.bus.put(key, bytes([k % 256]) * (k + 1))
    _, contracts = _allocate(obs, fleet, inst)
    assert sum(len(c.contracts) for c in contracts.values()) == len(inst.tasks)
    assert not fleet.dead()
    log = (fleet.workdir / "Robot1.log").read_text()
    assert "dropping bad message" in log
    assert log.count("dropping bad message") < 20  # once per sender and kind, not per message


def test_a_restarted_agent_resumes_from_its_journal_without_duplicates(running_fleet):
    inst = load_instance("paper-fig11")
    fleet, client = running_fleet(inst)
    everyone = {r.id for r in inst.robots}
    tenderer = tenderer_of("wave0", everyone)
    _, contracts = _allocate(client, fleet, inst)
    victim = max((r for r in contracts if r != tenderer), key=lambda r: len(contracts[r].contracts))
    journal = fleet.workdir / f"{victim}.journal.json"
    journaled = json.loads(journal.read_text())["contracts"]
    assert journaled  # it journaled what it confirmed
    fleet.kill(victim)
    expected = {j.job_id for j in jobs_of(inst, 0)}
    _wait_single_holders(client, expected, everyone - {victim})  # re-tendered to the others
    fleet.start_one(victim)  # restart: it reloads its journal
    client.wait_ready(timeout_s=30.0)
    resumed = re.findall(r"(\d+) contracts from the journal", fleet.log_path(victim).read_text())
    assert len(resumed) == 2 and int(resumed[-1]) == len(journaled) > 0, resumed  # it really resumed them
    # what it resumed was re-tendered meanwhile: the tenderer's state makes it drop them,
    # so once it answers again every job has exactly one holder
    _wait_single_holders(client, expected, everyone)


def test_execution_feedback_updates_credit_over_the_wire(running_fleet):
    """A contractor's result reaches the tenderer, which applies (7) once and tells the robot,
    however often the result arrives."""
    from tendernet.protocol.messages import Result, encode

    inst = load_instance("paper-sec41")
    fleet, client = running_fleet(inst)
    _, contracts = _allocate(client, fleet, inst)
    robot, held = next((r, c) for r, c in sorted(contracts.items()) if c.contracts)
    job = held.contracts[0].job
    result = Result(sender=robot, msg_id=client.next_id(), robot=robot, order_id="wave0", job_id=job.job_id,
                    completed=True)
    # as the robot would: to the tenderer's inbox, under its own key (the key names its sender)
    key = keys.inbox(fleet.config.name, robot, held.contracts[0].tenderer)

    def credit():
        client.bus.put(key, encode(result))  # the same result, again and again
        return client.contracts()[robot].credit.get(job.kind)

    for _ in range(5):
        client.bus.put(key, encode(result))
    wait_until(lambda: credit() is not None and credit() != 5.0, 20.0, "the credit never changed")
    seen = []
    t_end = time.monotonic() + 2.5  # > 2 state repeats (STATE_EVERY_S = 1 s) after it changed
    while time.monotonic() < t_end and len(seen) < 100:
        seen.append(credit())
        time.sleep(0.1)
    assert seen and set(seen) == {7.0}, seen  # 5 + xi, once


def test_order_reports_a_job_nobody_can_do_and_does_not_wait_for_it(running_fleet):
    """The unassignable rule, applied by the one feeder for every caller (here `order`)."""
    import msgspec

    from tendernet.agent.runtime.fleetctl import submit_orders
    from tendernet.protocol.instance import Task

    inst = load_instance("paper-fig10")
    fleet, _ = running_fleet(inst)
    nobody = Task(id="fly1", at=(1.0, 1.0), kind="move", requires={"fly": 1.0})
    with_it = msgspec.structs.replace(inst, tasks=[*inst.tasks, nobody])
    said: list[str] = []
    t0 = time.monotonic()
    held = submit_orders(fleet.config, with_it, "u1", 60.0, said.append)
    assert time.monotonic() - t0 < 30.0  # not the 60 s wait for a job nobody takes
    assert said == [f"order u1: {len(inst.tasks)} jobs allocated; 1 unassignable (no robot of the fleet is capable): "
                    "fly1"], said
    assert "u1/fly1" not in held and len(held) == len(inst.tasks)
    assert all(len(robots) == 1 for robots in held.values())
