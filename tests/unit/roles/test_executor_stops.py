"""The executor drives a job with stops step by step, reports once, and resumes after a restart."""

from __future__ import annotations

import itertools

import numpy as np

from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.executor import Executor
from tendernet.agent.roles.jobsteps import Step, job_steps
from tendernet.agent.roles.steplog import StepLog
from tendernet.protocol.messages import Award, HeldContract, JobSpec, Progress, Result
from tendernet.protocol.types import Stop
from tests.fakes import FakeDriver

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


# pick 1 at (1, 0), pick 2 at (1, 3), drive by (2, 3) without picking, place all 3 at (0, 5)
ORDER = JobSpec(job_id="o1", kind="pick", at=(1.0, 0.0), pieces=1, service_s=6.0,
                stops=[Stop(at=(1.0, 3.0), pieces=2, service_s=12.0), Stop(at=(2.0, 3.0)),
                       Stop(at=(0.0, 5.0), pieces=99)])


def test_the_steps_of_a_job_with_stops_pick_on_the_way_and_place_everything_at_the_last_stop():
    assert job_steps(ORDER) == [
        Step("goto", 0, 1.0, 0.0), Step("pick", 0, pieces=1, dwell_s=6.0),
        Step("goto", 1, 1.0, 3.0), Step("pick", 1, pieces=2, dwell_s=12.0),
        Step("goto", 2, 2.0, 3.0),
        Step("goto", 3, 0.0, 5.0), Step("place", 3, pieces=3),  # what was picked, not the stop's 99
    ]


def test_point_tasks_keep_their_steps():
    assert job_steps(JobSpec(job_id="a", at=(1.0, 2.0))) == [Step("goto", 0, 1.0, 2.0)]
    assert job_steps(JobSpec(job_id="b", kind="place", at=(1.0, 2.0), pieces=2)) == [
        Step("goto", 0, 1.0, 2.0), Step("place", 0, pieces=2)]
    assert job_steps(JobSpec(job_id="c", kind="pick", at=(1.0, 2.0), pieces=0)) == [Step("goto", 0, 1.0, 2.0)]


def _setup(driver: FakeDriver, held: list[HeldContract] | None = None, steplog: StepLog | None = None):
    bidder = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0),
                    next_id=nid)
    if held is None:
        bidder.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=1, robot="r", job=ORDER))
    else:
        bidder.held = list(held)  # as a restarted agent loads its journal
    return bidder, Executor(bidder, driver, nid, steplog=steplog)


def _work(driver: FakeDriver, ex: Executor, steps: int, t0: float = 0.0) -> list:
    """Complete ``steps`` commands in turn; returns every message the executor sent."""
    out = ex.tick(t0)
    for k in range(steps):
        driver.complete()
        out += ex.tick(t0 + k + 1)
    return [s.msg for s in out]


def test_the_executor_runs_every_step_in_order_and_reports_the_result_once():
    driver = FakeDriver()
    bidder, ex = _setup(driver)
    sent = _work(driver, ex, 7)
    assert [(c.action, c.x, c.y, c.pieces) for c in driver.commands] == [
        ("goto", 1.0, 0.0, 0), ("pick", 0.0, 0.0, 1), ("goto", 1.0, 3.0, 0), ("pick", 0.0, 0.0, 2),
        ("goto", 2.0, 3.0, 0), ("goto", 0.0, 5.0, 0), ("place", 0.0, 0.0, 3)]
    assert all(c.job_id == "o1" for c in driver.commands)
    assert len({c.cmd_id for c in driver.commands}) == 7  # one id per step
    results = [m for m in sent if isinstance(m, Result)]
    assert [(r.job_id, r.completed) for r in results] == [("o1", True)]
    assert [m.state for m in sent if isinstance(m, Progress)] == ["started", "arrived", "working", "working",
                                                                   "working"]
    assert bidder.held == [] and bidder.robot.start == (0.0, 5.0) and ex.finished == 1


def test_a_result_is_sent_only_after_the_last_step():
    driver = FakeDriver()
    _, ex = _setup(driver)
    sent = _work(driver, ex, 6)  # everything but the place
    assert not [m for m in sent if isinstance(m, Result)] and driver.last.action == "place"


def test_a_restarted_executor_resumes_inside_the_job_without_picking_again(tmp_path):
    path = tmp_path / "r.journal.json.steps"
    driver = FakeDriver()
    bidder, ex = _setup(driver, steplog=StepLog(path))
    _work(driver, ex, 3)  # at `at`, picked 1, at the second pick point: its pick is sent
    assert driver.last.action == "pick" and driver.last.pieces == 2
    pick_id = driver.last.cmd_id
    held = list(bidder.held)
    # the agent dies here; its journal held the list; a new process reads the step log
    driver2 = FakeDriver()
    _, ex2 = _setup(driver2, held=held, steplog=StepLog(path))
    ex2.tick(10.0)
    # it goes on with the pick under way, with the same id (a driver runs one id once)
    assert [(c.action, c.cmd_id, c.pieces) for c in driver2.commands] == [("pick", pick_id, 2)]
    driver2.complete()
    for k in range(4):
        ex2.tick(11.0 + k)
        if ex2.running is None:
            break
        driver2.complete()
    actions = [(c.action, c.pieces) for c in driver2.commands]
    assert actions == [("pick", 2), ("goto", 0), ("goto", 0), ("place", 3)]
    assert ("pick", 1) not in actions  # the first pick is never repeated
    assert ex2.finished == 1 and StepLog(path).get(StepLog.key("o", "o1")) is None  # forgotten once reported


def test_without_a_step_log_a_restart_starts_the_job_over():
    """What the journal alone gives (an agent without a journal path): the job starts over."""
    driver = FakeDriver()
    bidder, ex = _setup(driver)
    _work(driver, ex, 3)
    driver2 = FakeDriver()
    _, ex2 = _setup(driver2, held=list(bidder.held))
    ex2.tick(10.0)
    assert [c.action for c in driver2.commands] == ["goto"] and driver2.last.x == 1.0


def test_a_step_log_of_jobs_no_longer_held_is_dropped(tmp_path):
    path = tmp_path / "s"
    log = StepLog(path)
    log.record("o/gone", 3, "x.work")
    _setup(FakeDriver(), steplog=StepLog(path))
    assert StepLog(path).get("o/gone") is None


def test_an_unreadable_step_log_is_ignored(tmp_path):
    path = tmp_path / "s"
    path.write_bytes(b"{not json")
    driver = FakeDriver()
    _, ex = _setup(driver, steplog=StepLog(path))
    ex.tick(0.0)
    assert driver.last.action == "goto" and driver.last.x == 1.0
