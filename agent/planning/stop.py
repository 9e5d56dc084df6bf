"""When the GA stops (section 3.2.2, step 6): stop criteria, PyVRP style.

The paper stops at a maximum number of generations (Table 6: 50) or when the best
individual has not changed for 10 generations.  A bidder also has a wall-clock budget:
its answer is useless once the tenderer's bid deadline has passed, so pricing must be
interruptible.  Criteria are small frozen objects called once per generation; they hold
no state, so one object can serve many GA runs.  Time enters planning only through the
clock a :class:`Deadline` is given, which keeps the core testable with a fake clock.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

Clock = Callable[[], float]


class StopCriterion(Protocol):
    """Decides, before each generation, whether the GA stops.

    ``generation``: generations done so far (0 before the first).  ``stagnant`` (B,):
    per list, how many generations its best cost has not improved.
    """

    def __call__(self, generation: int, stagnant: np.ndarray) -> bool: ...


@dataclass(frozen=True)
class MaxGenerations:
    """Stop after ``generations`` generations (Table 6: 50)."""

    generations: int

    def __post_init__(self) -> None:
        if self.generations < 0:
            raise ValueError(f"generations < 0 not understood ({self.generations}).")

    def __call__(self, generation: int, stagnant: np.ndarray) -> bool:
        return generation >= self.generations


@dataclass(frozen=True)
class Stagnation:
    """Stop once every list's best cost has been unchanged for ``generations`` generations.

    The GA is batched (B lists at once), so it runs on while any list still improves.
    """

    generations: int

    def __post_init__(self) -> None:
        if self.generations < 1:
            raise ValueError(f"stagnation < 1 not understood ({self.generations}).")

    def __call__(self, generation: int, stagnant: np.ndarray) -> bool:
        return bool(np.all(stagnant >= self.generations))


@dataclass(frozen=True)
class Deadline:
    """Stop once ``clock()`` reaches ``at`` (same clock, same units: seconds by default).

    Checked between generations, so a run overshoots ``at`` by at most one generation.
    """

    at: float
    clock: Clock = time.monotonic

    @classmethod
    def after(cls, seconds: float, clock: Clock = time.monotonic) -> Deadline:
        """A deadline ``seconds`` from now on ``clock``."""
        if seconds < 0:
            raise ValueError(f"deadline budget < 0 not understood ({seconds}).")
        return cls(clock() + seconds, clock)

    def __call__(self, generation: int, stagnant: np.ndarray) -> bool:
        return self.clock() >= self.at


@dataclass(frozen=True, init=False)
class FirstOf:
    """Stop as soon as any of the criteria says so."""

    criteria: tuple[StopCriterion, ...]

    def __init__(self, *criteria: StopCriterion) -> None:
        if not criteria:
            raise ValueError("FirstOf() without criteria not understood.")
        object.__setattr__(self, "criteria", tuple(criteria))

    def __call__(self, generation: int, stagnant: np.ndarray) -> bool:
        return any(c(generation, stagnant) for c in self.criteria)
