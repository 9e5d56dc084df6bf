"""The executor: runs the robot's task list through a driver, one contract at a time.

For the contract at the head of the list it sends the chassis to the job's point, then
has the arm pick or place (``pick``/``load`` jobs pick, ``place``/``unload`` jobs place,
others need no arm work), and reports the result to the tenderer, which updates the
credit (7).  While a job runs it stays first in the list (the bidder never re-orders it).
Commands are re-sent with the same id until the driver reports back (a driver runs a
command once per id), so a lost command only costs time.  Completions come from the
driver's thread into a queue; everything else runs in the agent's loop.
"""

from __future__ import annotations

import hashlib
import queue
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal

from tendernet.agent.drivers.base import Completion, Driver
from tendernet.agent.roles.bidder import Bidder
from tendernet.agent.roles.send import Send
from tendernet.protocol.messages import HeldContract, Progress, Result
from tendernet.protocol.types import ID_MAX

ARM_ACTION = {"pick": "pick", "load": "pick", "place": "place", "unload": "place"}
# A command with no word back is sent again (same id) after this long: a lost command or
# completion costs at most this much, and a driver runs each id once, so repeats are free.
RESEND_S = 2.0


@dataclass
class _Running:
    contract: HeldContract
    phase: Literal["goto", "work"]
    cmd_id: str
    sent_at: float


class Executor:
    def __init__(self, bidder: Bidder, driver: Driver, next_id: Callable[[], str], resend_s: float = RESEND_S,
                 wake: Callable[[], None] = lambda: None) -> None:
        self.bidder, self.driver, self.next_id, self.resend_s = bidder, driver, next_id, resend_s
        self.completions: queue.SimpleQueue[Completion] = queue.SimpleQueue()

        def on_complete(done: Completion) -> None:  # the driver's thread: enqueue, wake the loop
            self.completions.put(done)
            wake()

        driver.on_complete(on_complete)
        self.running: _Running | None = None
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

    def _send(self, now: float) -> None:
        assert self.running is not None
        run, job = self.running, self.running.contract.job
        if run.phase == "goto":
            self.driver.goto(job.at[0], job.at[1], run.cmd_id, job_id=job.job_id)
        elif ARM_ACTION[job.kind] == "pick":
            self.driver.pick(job.pieces, run.cmd_id, job_id=job.job_id)
        else:
            self.driver.place(job.pieces, run.cmd_id, job_id=job.job_id)
        run.sent_at = now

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
            out += self._on_completion(done, now)
        run = self.running
        held = self.bidder.held
        if run is not None and (not held or held[0] is not run.contract):
            self.driver.cancel()  # the contract was withdrawn while it ran
            self.running = None
            self.bidder.stop_executing()
            run = None
        if run is None and held:
            head = self.bidder.start_executing()
            self.running = _Running(head, "goto", self._cmd_id(head.job.job_id, "goto"), now)
            self._send(now)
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
            self.running = None
            return out
        job = run.contract.job
        if run.phase == "goto" and job.kind in ARM_ACTION and job.pieces > 0:
            run.phase, run.cmd_id = "work", self._cmd_id(job.job_id, "work")
            self._send(now)
            return [self._progress("arrived")]
        out = [self._result(True)]
        self.finished += 1
        self.bidder.complete(run.contract)
        self.running = None
        return out
