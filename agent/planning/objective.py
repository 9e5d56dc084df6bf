"""What a plan is optimised for: the fleet's makespan or its total distance (issue 10).

* ``"makespan"`` (the default): minimise the latest completion time over the robots,
  where a robot's completion time is its route length (8) over its speed plus the
  service time (arm dwell, ``service_s``) of each of its tasks, plus whatever it has
  already committed to (the executing task).  Ties are broken by the total distance (9).
* ``"distance"``: minimise the total distance (9), the paper's objective (2) and what
  section 4.2 reports; plans are exactly the ones tendernet made before the objective existed.

Plans are compared by a key (:func:`plan_key`): ``(makespan, total distance)``
lexicographically under ``"makespan"``, ``(total distance, 0)`` under ``"distance"``.
"""

from __future__ import annotations

from typing import Literal

import numpy as np

ObjectiveName = Literal["makespan", "distance"]
OBJECTIVES: tuple[str, ...] = ("makespan", "distance")
DEFAULT_OBJECTIVE: ObjectiveName = "makespan"
# makespans within this relative tolerance count as equal (then the total distance decides)
TIE = 1e-9


def check_objective(objective: object) -> ObjectiveName:
    """``objective`` if it names one, else ValueError naming it."""
    if objective not in OBJECTIVES:
        raise ValueError(f"objective {objective!r} not understood; expected 'makespan' or 'distance'.")
    return objective  # type: ignore[return-value]  # checked just above: one of ObjectiveName's values


def route_times(lengths: np.ndarray, speed: np.ndarray, dwell: np.ndarray,
                offset: np.ndarray | float = 0.0) -> np.ndarray:
    """Completion time per robot: ``offset`` (already committed) + length / speed + dwell.

    For jobs with stops ``lengths`` are route costs (8) that include each job's internal
    route and ``dwell`` sums every stop's service time too (``jobs.py``): the same formula.
    """
    return offset + np.asarray(lengths, dtype=np.float64) / speed + dwell


def plan_key(objective: str, times: np.ndarray, lengths: np.ndarray) -> tuple[float, float]:
    """What a plan is compared by, smaller is better: see the module docstring."""
    total = float(np.sum(lengths))
    if objective == "distance":
        return total, 0.0
    return float(np.max(times, initial=0.0)), total


def better(a: tuple[float, float], b: tuple[float, float], gain: float = TIE) -> bool:
    """Key ``a`` improves on ``b``: its first figure by more than ``gain`` (relative), or the
    first no worse and the second by more than ``gain``."""
    if a[0] < b[0] - gain * max(abs(b[0]), 1e-12):
        return True
    return a[0] <= b[0] and a[1] < b[1] - gain * max(abs(b[1]), 1e-12)
