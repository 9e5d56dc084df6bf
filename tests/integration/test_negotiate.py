"""`tendernet negotiate` and fleets of agent processes, over real Zenoh sessions."""

from __future__ import annotations

import json
import subprocess
import sys
import time

import pytest
from tendernet.agent.catalog import load_instance
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.agent.roles.election import tenderer_of
from tendernet.agent.runtime.negotiate import allocate_wave, holders, jobs_of
from tendernet.protocol import keys
from tendernet.protocol.instance import decode_plan
from tendernet.protocol.messages import Order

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


def _allocate(obs, fleet, inst, order_id="wave0"):
    jobs = jobs_of(inst, 0)
    order = Order(sender="feeder", msg_id=obs.next_id(), order_id=order_id, jobs=jobs)
    return order, allocate_wave(obs, order, {j.job_id for j in jobs}, 60.0, fleet)


def _wait_single_holders(obs, expected: set[str], alive: set[str], timeout_s: float = 40.0):
    deadline = time.monotonic() + timeout_s
    held = {}
    while time.monotonic() < deadline:
        contracts = obs.contracts()
        held = holders(contracts, "wave0")
        if set(contracts) <= alive and all(len(held.get(j, [])) == 1 for j in expected):
            return held
        time.sleep(0.2)
    raise AssertionError(f"not every job held exactly once: {held}")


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
        for key in (keys.inbox(f, "Robot1"), keys.order(f, "bad"), keys.news(f, "x"), keys.reply(f, "x"),
                    keys.caps(f, "Robot2")):
            obs.bus.put(key, bytes([k % 256]) * (k + 1))
    _, contracts = _allocate(obs, fleet, inst)
    assert sum(len(c.contracts) for c in contracts.values()) == len(inst.tasks)
    assert not fleet.dead()
    log = (fleet.workdir / "Robot1.log").read_text()
    assert "dropping bad message" in log
    assert log.count("dropping bad message") < 20  # once per sender and kind, not per message


def test_a_restarted_agent_resumes_from_its_journal_without_duplicates(running_fleet):
    inst = load_instance("paper-fig11")
    fleet, obs = running_fleet(inst)
    everyone = {r.id for r in inst.robots}
    tenderer = tenderer_of("wave0", everyone)
    _, contracts = _allocate(obs, fleet, inst)
    victim = max((r for r in contracts if r != tenderer), key=lambda r: len(contracts[r].contracts))
    journal = fleet.workdir / f"{victim}.journal.json"
    assert journal.exists() and json.loads(journal.read_text())  # it journaled what it confirmed
    fleet.kill(victim)
    expected = {j.job_id for j in jobs_of(inst, 0)}
    _wait_single_holders(obs, expected, everyone - {victim})  # re-tendered to the others
    fleet.start_one(victim, k=list(everyone).index(victim))  # restart: it reloads its journal
    obs.wait_for({victim}, timeout_s=30.0, fleet=fleet)
    time.sleep(3.0)  # long enough for the tenderer's state to reach it
    _wait_single_holders(obs, expected, everyone)  # what it held went back: nothing held twice


def test_execution_feedback_updates_credit_over_the_wire(running_fleet):
    """A contractor's result reaches the tenderer, which applies (7) and tells the robot."""
    from tendernet.protocol.messages import Result, encode

    inst = load_instance("paper-sec41")
    fleet, obs = running_fleet(inst)
    _, contracts = _allocate(obs, fleet, inst)
    robot, held = next((r, c) for r, c in sorted(contracts.items()) if c.contracts)
    job = held.contracts[0].job
    result = Result(sender=robot, msg_id=obs.next_id(), robot=robot, order_id="wave0", job_id=job.job_id,
                    completed=True)
    deadline = time.monotonic() + 20
    credit = {}
    while time.monotonic() < deadline:
        obs.bus.put(keys.reply(fleet.config.name, "wave0"), encode(result))  # repeats are idempotent
        time.sleep(0.5)
        credit = obs.contracts()[robot].credit
        if credit.get(job.kind) == 7.0:
            break
    assert credit.get(job.kind) == 7.0  # 5 + xi, once, however often the result arrived
