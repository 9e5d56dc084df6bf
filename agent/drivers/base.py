"""The driver interface the agent's executor uses; a real robot plugs in by implementing it.

A driver turns the executor's intentions into a robot's actions and reports back:

* ``goto(x, y, cmd_id, job_id)``: drive the chassis to a point (the driver plans the path);
* ``pick(pieces, cmd_id, job_id)`` / ``place(...)``: the arm works, the chassis stands;
* ``cancel()``: stop what is running;
* ``state()``: the latest pose and mode, or None before the first report;
* completions arrive through the callback given to ``on_complete``, from any thread: the
  agent only enqueues them.  A command repeated with the same ``cmd_id`` must not run
  twice; its completion may be reported again.  ``cmd_id`` is opaque; ``job_id`` names
  the contract the command serves, for the robot's own logs (it may be ignored).

Commands return at once; a driver never blocks the agent's loop.

Optional: a driver of a body with a battery reports ``DriverState.soc`` and may offer
``charge(cmd_id, job_id)`` (:class:`Charger`): charge to full at the charger it stands at,
completed ``done`` when full, ``rejected`` away from a charger or at an occupied one.

A job with stops (a pick by order) needs nothing more of a driver: the executor sends it
as a sequence of these commands, one at a time, each after the previous one completed
(goto and pick at each pick point, goto and place at the last stop;
``agent/roles/jobsteps.py``), and ``DriverState.load`` reports the pieces on board.
After an agent restart the executor may repeat the command that was under way with the
same ``cmd_id``: the run-once rule above is what keeps a pick from being done twice.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol, runtime_checkable


@dataclass(frozen=True)
class DriverState:
    x: float
    y: float
    mode: Literal["idle", "moving", "dwell"]
    t: float  # the robot's clock: wall seconds for a real robot, simulated for the twin
    load: int = 0
    soc: float | None = None  # state of charge 0..1, if the body reports one


@dataclass(frozen=True)
class Completion:
    cmd_id: str
    kind: Literal["arrived", "done", "cancelled", "rejected"]
    t: float
    detail: str = ""


@runtime_checkable
class Driver(Protocol):
    def goto(self, x: float, y: float, cmd_id: str, job_id: str = "") -> None: ...

    def pick(self, pieces: int, cmd_id: str, job_id: str = "") -> None: ...

    def place(self, pieces: int, cmd_id: str, job_id: str = "") -> None: ...

    def cancel(self) -> None: ...

    def state(self) -> DriverState | None: ...

    def on_complete(self, callback: Callable[[Completion], None]) -> None: ...


@runtime_checkable
class Charger(Protocol):
    """A driver whose body can charge (the twin's, with a ``[battery]``)."""

    def charge(self, cmd_id: str, job_id: str = "") -> None: ...


@runtime_checkable
class TimedArm(Protocol):
    """A driver whose arm takes the time it is told (the twin's): ``pick`` and ``place`` accept
    ``dwell_s``, the job's own arm time, so the body dwells what the plan priced.  A real
    robot's arm takes what it takes; its driver need not be one."""

    def pick(self, pieces: int, cmd_id: str, job_id: str = "", dwell_s: float | None = None) -> None: ...

    def place(self, pieces: int, cmd_id: str, job_id: str = "", dwell_s: float | None = None) -> None: ...

    def timed_arm(self) -> bool: ...
