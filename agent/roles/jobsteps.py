"""What a job asks of the robot, in order: the driver commands the executor sends for it.

* A point task (no ``stops``): drive to ``at``; then, if its ``kind`` is an arm action
  (``pick``/``load`` pick, ``place``/``unload`` place) and it has ``pieces``, that arm work.
* A job with stops (a pick by order, ``protocol.types.Stop``): drive to ``at`` and pick
  its ``pieces``; then drive to each stop in the order given and pick that stop's
  ``pieces``; the **last stop is a place of every piece the job picked** (its own
  ``pieces`` is not used).  A point with no pieces is driven to and not worked at; a job
  that picked nothing places nothing.  The ``kind`` of a job with stops names it (credit
  (7) is kept per kind) but does not change what the arm does: the stops do.

The rule is positional on purpose: the builder of an order's job puts the pick points
first and the picking area last, and the robot then carries the tote from the first pick
to the drop-off without anyone restating what is in it.  Pure: a job in, steps out.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from tendernet.protocol.messages import JobSpec

ARM_ACTION = {"pick": "pick", "load": "pick", "place": "place", "unload": "place"}

Action = Literal["goto", "pick", "place"]


@dataclass(frozen=True)
class Step:
    action: Action
    point: int  # 0 = the job's ``at``, k = its k-th stop
    x: float = 0.0
    y: float = 0.0
    pieces: int = 0
    # the arm's time the job gives this step (its ``service_s`` or its stop's), None: not given
    # (0), the body takes its own; the twin then dwells exactly what the planner priced
    dwell_s: float | None = None

    @property
    def phase(self) -> str:
        """The tail of this step's command id: ``goto``/``work`` at ``at``, ``goto.k``/``work.k`` at stop k."""
        word = "goto" if self.action == "goto" else "work"
        return word if self.point == 0 else f"{word}.{self.point}"


def _given(service_s: float) -> float | None:
    """A dwell the job gives (> 0), else None: 0 is the format's default, "not said"."""
    return float(service_s) if service_s > 0 else None


def job_steps(job: JobSpec) -> list[Step]:
    """The driver commands of ``job``, in execution order (see the module docstring)."""
    x, y = job.at
    steps = [Step("goto", 0, float(x), float(y))]
    if not job.stops:
        action = ARM_ACTION.get(job.kind)
        if action is not None and job.pieces > 0:
            steps.append(Step(action, 0, pieces=job.pieces, dwell_s=_given(job.service_s)))  # type: ignore[arg-type]
        return steps
    picked = 0
    if job.pieces > 0:
        steps.append(Step("pick", 0, pieces=job.pieces, dwell_s=_given(job.service_s)))
        picked += job.pieces
    for k, stop in enumerate(job.stops, start=1):
        steps.append(Step("goto", k, float(stop.at[0]), float(stop.at[1])))
        last = k == len(job.stops)
        if last and picked > 0:
            steps.append(Step("place", k, pieces=picked, dwell_s=_given(stop.service_s)))
        elif not last and stop.pieces > 0:
            steps.append(Step("pick", k, pieces=stop.pieces, dwell_s=_given(stop.service_s)))
            picked += stop.pieces
    return steps
