"""The executor: runs the robot's task list through a driver, one contract at a time.

For the contract at the head of the list it sends the driver the job's steps
(:mod:`~tendernet.agent.roles.jobsteps`): for a point task, drive to its point, then
the arm picks or places (``pick``/``load`` jobs pick, ``place``/``unload`` jobs place,
others need no arm work); for a job with stops, drive to ``at`` and pick, then to each
stop in turn and pick there, and at the last stop place everything picked.  It reports
the result once, when the last step is done, to the tenderer, which updates the credit
(7).  While a job runs it stays first in the list (the bidder never re-orders it).
Commands are re-sent with the same id until the driver reports back (a driver runs a
command once per id), so a lost command only costs time.  Completions come from the
driver's thread into a queue; everything else runs in the agent's loop.

Before each step's command goes out, the step and its id are recorded in the
:class:`~tendernet.agent.roles.steplog.StepLog` (a file beside the journal, when the
agent has one): a restarted agent resumes the job it was executing at that step, with
that id, so pieces already picked are not picked again (``steplog.py``).

With a battery (a :class:`~tendernet.agent.roles.battery.Recharger`): when the list is
empty and the charge is low the robot drives to a charger and charges; no job starts
until it is full (contracts that arrive meanwhile wait in the list; ``battery.py``).
"""

from __future__ import annotations

import hashlib
import queue
from collections.abc import Callable
from dataclasses import dataclass

from tendernet.agent.drivers.base import Completion, Driver, TimedArm
from tendernet.agent.roles.battery import Recharger
from tendernet.agent.roles.bidder import Bidder
from tendernet.agent.roles.jobsteps import ARM_ACTION, Step, job_steps
from tendernet.agent.roles.send import Send
from tendernet.agent.roles.steplog import StepLog
from tendernet.protocol.messages import HeldContract, Progress, Result
from tendernet.protocol.types import ID_MAX

__all__ = ["ARM_ACTION", "RESEND_S", "Executor"]
# A command with no word back is sent again (same id) after this long: a lost command or
# completion costs at most this much, and a driver runs each id once, so repeats are free.
RESEND_S = 2.0


@dataclass
class _Running:
    contract: HeldContract
    steps: list[Step]
    index: int  # the step under way
    cmd_id: str
    sent_at: float

    @property
    def step(self) -> Step:
        return self.steps[self.index]

    @property
    def key(self) -> str:
        return StepLog.key(self.contract.order_id, self.contract.job.job_id)


class Executor:
    def __init__(self, bidder: Bidder, driver: Driver, next_id: Callable[[], str], resend_s: float = RESEND_S,
                 wake: Callable[[], None] = lambda: None, steplog: StepLog | None = None,
                 recharger: Recharger | None = None) -> None:
        self.bidder, self.driver, self.next_id, self.resend_s = bidder, driver, next_id, resend_s
        self.recharger = recharger
        self.steplog = StepLog() if steplog is None else steplog
        # records of jobs this robot no longer holds (withdrawn while it was down) go
        self.steplog.keep_only({StepLog.key(h.order_id, h.job.job_id) for h in bidder.held})
        self.completions: queue.SimpleQueue[Completion] = queue.SimpleQueue()

        def on_complete(done: Completion) -> None:  # the driver's thread: enqueue, wake the loop
            self.completions.put(done)
            wake()

        driver.on_complete(on_complete)
        self.running: _Running | None = None
        # set by the agent while it reconciles (resumed from a pause, a lost journal): no job
        # of the list starts, as it may have been given to another robot meanwhile
        self.hold = False
        self.finished = 0
        self.failed = 0
        self._n = 0

    def _cmd_id(self, job_id: str, phase: str) -> str:
        """A command id unique per boot of this agent (``next_id`` carries the boot id).

        Opaque to everyone else: the job travels in its own field.  Ids are never cut
        (two cut ids could collide and the body would replay the wrong completion); one
        that would be too long for the wire is replaced by a digest of itself.
        """
        self._n += 1
        cmd_id = f"{self.next_id()}.{phase}"
        if len(cmd_id) > ID_MAX:
            cmd_id = f"{hashlib.blake2b(cmd_id.encode(), digest_size=16).hexdigest()}.{phase}"
        return cmd_id

    def _arm_time(self, step: Step) -> dict[str, float]:
        """The job's arm time for a driver that takes it (the twin: it then dwells what was priced)."""
        if step.dwell_s is None or not isinstance(self.driver, TimedArm):
            return {}
        return {"dwell_s": step.dwell_s}

    def _send(self, now: float) -> None:
        assert self.running is not None
        run, job_id = self.running, self.running.contract.job.job_id
        step = run.step
        if step.action == "goto":
            self.driver.goto(step.x, step.y, run.cmd_id, job_id=job_id)
        elif step.action == "pick":
            self.driver.pick(step.pieces, run.cmd_id, job_id=job_id, **self._arm_time(step))
        else:
            self.driver.place(step.pieces, run.cmd_id, job_id=job_id, **self._arm_time(step))
        run.sent_at = now

    def _begin(self, run: _Running, index: int, now: float, cmd_id: str | None = None) -> None:
        """Step ``index`` of ``run`` starts: recorded first (a restart resumes it), then sent."""
        run.index = index
        run.cmd_id = self._cmd_id(run.contract.job.job_id, run.step.phase) if cmd_id is None else cmd_id
        self.steplog.record(run.key, index, run.cmd_id)
        self._send(now)

    def _finish(self, run: _Running) -> None:
        self.steplog.forget(run.key)
        self.running = None

    def _progress(self, state: str) -> Send:
        c = self.running.contract  # type: ignore[union-attr]
        return Send("reply", c.order_id, Progress(sender=self.bidder.robot.id, msg_id=self.next_id(),
                                              robot=self.bidder.robot.id, order_id=c.order_id, job_id=c.job.job_id,
                                              state=state))  # type: ignore[arg-type]

    def _result(self, ok: bool) -> Send:
        c = self.running.contract  # type: ignore[union-attr]
        return Send("reply", c.order_id, Result(sender=self.bidder.robot.id, msg_id=self.next_id(),
                                            robot=self.bidder.robot.id, order_id=c.order_id, job_id=c.job.job_id,
                                            completed=ok))

    def tick(self, now: float) -> list[Send]:
        out: list[Send] = []
        while True:
            try:
                done = self.completions.get_nowait()
            except queue.Empty:
                break
            if self.recharger is not None and self.recharger.on_completion(done, now):
                continue
            out += self._on_completion(done, now)
        run = self.running
        held = self.bidder.held
        if run is not None and (not held or held[0] is not run.contract):
            self.driver.cancel()  # the contract was withdrawn while it ran
            self._finish(run)
            self.bidder.stop_executing()
            run = None
        charging = self.recharger is not None and self.recharger.away
        if charging:
            self.recharger.tick(now)  # type: ignore[union-attr]
        elif run is None and not held and self.recharger is not None:
            self.recharger.maybe_start(now, self.driver.state())
            charging = self.recharger.away
        if run is None and held and not charging and not self.hold:
            self.bidder.tidy_if_quiet(now, 0.0)  # the head to start is the tidied list's
            head = self.bidder.start_executing()
            steps = job_steps(head.job)
            self.running = run = _Running(head, steps, 0, "", now)
            resume = self.steplog.get(run.key)
            if resume is not None and 0 <= resume[0] < len(steps):
                # a restart inside this job: go on where it was, with the same command id,
                # which the driver runs once (steplog.py); earlier steps are not repeated
                self._begin(run, resume[0], now, cmd_id=resume[1])
            else:
                self._begin(run, 0, now)
            out.append(self._progress("started"))
        elif run is not None and now - run.sent_at >= self.resend_s:
            self._send(now)  # no word yet: say it again, same id
        return out

    def _on_completion(self, done: Completion, now: float) -> list[Send]:
        run = self.running
        if run is None or done.cmd_id != run.cmd_id:
            return []  # a repeat of something already handled
        if done.kind in ("cancelled", "rejected"):
            out = [self._result(False)]
            self.failed += 1
            st = self.driver.state()
            self.bidder.fail(run.contract, None if st is None else (st.x, st.y))
            self._finish(run)
            return out
        if run.index + 1 < len(run.steps):
            arrived, point = run.step.action == "goto", run.step.point
            self._begin(run, run.index + 1, now)
            if not arrived:
                return []
            # at `at`, as for a point task with arm work; at a further stop: working through the job
            return [self._progress("arrived" if point == 0 else "working")]
        out = [self._result(True)]  # the last step: the result, once
        self.finished += 1
        self.bidder.complete(run.contract)
        self._finish(run)
        return out
