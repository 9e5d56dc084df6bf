"""The executor runs the held list through a driver (a FakeDriver here, a real Bidder)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.executor import Executor
from tendernet.protocol.messages import Award, Cancel, JobSpec, Progress, Result
from tests.fakes import FakeDriver

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


def setup(*jobs: JobSpec, resend_s: float = 2.0):
    bidder = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0),
                    next_id=nid)
    for k, job in enumerate(jobs):
        bidder.on_award(Award(sender="t", msg_id=f"a{k}", order_id="o", round=k + 1, robot="r", job=job))
    driver = FakeDriver()
    wakes = []
    ex = Executor(bidder, driver, nid, resend_s=resend_s, wake=lambda: wakes.append(1))
    return bidder, driver, ex, wakes


def msgs(out):
    return [s.msg for s in out]


def results(out):
    return [(m.job_id, m.completed) for m in msgs(out) if isinstance(m, Result)]


J1 = JobSpec(job_id="j1", at=(1.0, 0.0))
J2 = JobSpec(job_id="j2", at=(2.0, 0.0))


def test_the_head_starts_with_a_goto_naming_its_job_and_is_resent_with_the_same_id():
    bidder, driver, ex, _ = setup(J1, resend_s=2.0)
    out = ex.tick(0.0)
    assert [(c.action, c.x, c.y, c.job_id) for c in driver.commands] == [("goto", 1.0, 0.0, "j1")]
    assert isinstance(out[0].msg, Progress) and out[0].msg.state == "started" and out[0].dest == "reply"
    assert bidder.executing == 1
    first = driver.last.cmd_id
    assert ex.tick(1.9) == [] and len(driver.commands) == 1  # not yet
    ex.tick(2.0)
    assert [c.cmd_id for c in driver.commands] == [first, first]  # said again, same id
    ex.tick(3.0)
    assert len(driver.commands) == 2  # the resend timer restarted at 2.0
    ex.tick(4.0)
    assert len(driver.commands) == 3 and {c.cmd_id for c in driver.commands} == {first}


def test_a_contract_withdrawn_while_it_runs_cancels_the_driver_and_the_next_one_starts():
    bidder, driver, ex, _ = setup(J1, J2)
    ex.tick(0.0)
    running = driver.last.job_id
    other = "j2" if running == "j1" else "j1"
    assert bidder.on_cancel(Cancel(sender="t", msg_id="c", order_id="o", job_id=running, robot="r"))
    ex.tick(0.1)
    assert driver.cancels == 1
    assert driver.last.job_id == other and driver.last.action == "goto"  # the next contract started
    assert bidder.executing == 1 and ex.running is not None and ex.running.contract.job.job_id == other
    assert bidder.on_cancel(Cancel(sender="t", msg_id="c2", order_id="o", job_id=other, robot="r"))
    ex.tick(0.2)
    assert driver.cancels == 2 and ex.running is None and bidder.executing == 0 and bidder.held == []
    n = len(driver.commands)
    ex.tick(10.0)
    assert len(driver.commands) == n  # nothing left to (re)send


@pytest.mark.parametrize("kind", ["rejected", "cancelled"])
def test_a_rejected_or_cancelled_command_fails_the_contract(kind):
    bidder, driver, ex, _ = setup(J1)
    ex.tick(0.0)
    driver.set_state(0.5, 0.25)
    driver.complete(driver.last.cmd_id, kind)
    out = ex.tick(0.1)
    assert results(out) == [("j1", False)]
    assert bidder.held == [] and bidder.completed == [] and bidder.executing == 0
    assert bidder.robot.start == (0.5, 0.25)  # it stays where it stopped
    assert ex.failed == 1 and ex.finished == 0 and ex.running is None


def test_a_pick_job_drives_then_picks_its_pieces_then_reports_success():
    job = JobSpec(job_id="p1", kind="pick", at=(3.0, 4.0), pieces=5)
    bidder, driver, ex, wakes = setup(job)
    ex.tick(0.0)
    goto = driver.last
    assert (goto.action, goto.x, goto.y, goto.job_id) == ("goto", 3.0, 4.0, "p1")
    driver.complete(goto.cmd_id)  # arrived
    assert wakes == [1]  # the completion woke the loop
    out = ex.tick(0.1)
    pick = driver.last
    assert (pick.action, pick.pieces, pick.job_id) == ("pick", 5, "p1") and pick.cmd_id != goto.cmd_id
    assert [m.state for m in msgs(out) if isinstance(m, Progress)] == ["arrived"] and results(out) == []
    driver.complete(pick.cmd_id)  # done
    out = ex.tick(0.2)
    assert results(out) == [("p1", True)]
    assert bidder.held == [] and [h.job.job_id for h in bidder.completed] == ["p1"]
    assert bidder.completed[0].done and bidder.robot.start == (3.0, 4.0) and ex.finished == 1


def test_a_place_job_places_and_a_move_job_needs_no_arm():
    place = JobSpec(job_id="u1", kind="unload", at=(1.0, 0.0), pieces=2)
    _, driver, ex, _ = setup(place)
    ex.tick(0.0)
    driver.complete()
    ex.tick(0.1)
    assert (driver.last.action, driver.last.pieces, driver.last.job_id) == ("place", 2, "u1")
    _, driver, ex, _ = setup(J1)
    ex.tick(0.0)
    driver.complete()
    assert results(ex.tick(0.1)) == [("j1", True)] and [c.action for c in driver.commands] == ["goto"]


def test_a_repeated_completion_changes_nothing():
    bidder, driver, ex, _ = setup(J1, J2)
    ex.tick(0.0)
    first = driver.last.cmd_id
    driver.complete(first)
    out = ex.tick(0.1)
    assert len(results(out)) == 1 and ex.finished == 1
    second = driver.last.cmd_id  # the next contract started in the same tick
    assert second != first
    held = list(bidder.held)
    driver.complete(first)  # the driver reports the old command again
    driver.complete(first, "rejected")  # and late nonsense about it
    assert ex.tick(0.2) == []
    assert ex.finished == 1 and ex.failed == 0 and bidder.held == held and len(bidder.completed) == 1
    assert ex.running is not None and ex.running.cmd_id == second


def test_command_ids_never_collide_even_for_the_longest_ids():
    """Ids may be 128 characters; cutting "robot.job.phase.n" to length made goto and pick collide."""
    long_robot, long_job = "r" * 128, "j" * 128
    bidder = Bidder(RobotSpec(long_robot, (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0),
                    next_id=lambda: f"{long_robot}.{next(_ids)}")
    job = JobSpec(job_id=long_job, kind="pick", at=(1.0, 0.0), pieces=1)
    bidder.on_award(Award(sender="t", msg_id="a", order_id="o", round=1, robot=long_robot, job=job))
    driver = FakeDriver()
    ex = Executor(bidder, driver, bidder.next_id)
    ex.tick(0.0)
    goto = driver.last
    driver.complete(goto.cmd_id)
    ex.tick(0.1)
    pick = driver.last
    assert pick.action == "pick" and pick.cmd_id != goto.cmd_id
    assert max(len(goto.cmd_id), len(pick.cmd_id)) <= 128  # the wire's Id
    assert goto.job_id == pick.job_id == long_job  # the job travels in its own field
