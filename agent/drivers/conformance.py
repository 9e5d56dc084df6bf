"""The conformance kit: what every driver must do, as checks any test can run.

A driver under test comes with a ``pump`` (let its robot act for a while, e.g. wait on a
real clock) and the robot's start pose; every check drives it and asserts on what it
reports.  `tests/integration/test_twin.py` runs the kit against :class:`TwinDriver` with
the twin as a real process; a real robot's driver runs the same kit on the floor.
"""

from __future__ import annotations

import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from tendernet.agent.drivers.base import Completion, Driver


@dataclass
class Harness:
    driver: Driver
    wait: Callable[[float], None]  # let the robot act for this many wall seconds
    start: tuple[float, float]
    reachable: tuple[float, float]  # a free point a few metres away
    tolerance_m: float = 0.1  # positioning (Table 7: +-40 mm; with margin for sampling)
    dwell_per_piece_s: tuple[float, float] = (5.0, 8.0)
    timeout_s: float = 30.0
    completions: list[Completion] = field(default_factory=list)
    _lock: threading.Lock = field(default_factory=threading.Lock)

    def __post_init__(self) -> None:
        def record(c: Completion) -> None:
            with self._lock:
                self.completions.append(c)

        self.driver.on_complete(record)

    def await_completion(self, cmd_id: str) -> Completion:
        waited = 0.0
        while waited < self.timeout_s:
            with self._lock:
                for c in self.completions:
                    if c.cmd_id == cmd_id:
                        return c
            self.wait(0.05)
            waited += 0.05
        raise AssertionError(f"no completion for {cmd_id!r} within {self.timeout_s} s")


def check_reports_state(h: Harness) -> None:
    waited = 0.0
    while h.driver.state() is None and waited < h.timeout_s:
        h.wait(0.05)
        waited += 0.05
    state = h.driver.state()
    assert state is not None, "the driver never reported a state"
    assert math.dist((state.x, state.y), h.start) < h.tolerance_m + 0.5


def check_goto_arrives(h: Harness) -> None:
    h.driver.goto(*h.reachable, cmd_id="conf-goto-1")
    done = h.await_completion("conf-goto-1")
    assert done.kind == "arrived", done
    h.wait(0.2)
    state = h.driver.state()
    assert state is not None and math.dist((state.x, state.y), h.reachable) < h.tolerance_m
    assert state.mode == "idle"


def check_repeated_command_runs_once(h: Harness) -> None:
    before = h.driver.state()
    assert before is not None
    h.driver.goto(*h.reachable, cmd_id="conf-goto-1")  # the same id again: already done
    done = h.await_completion("conf-goto-1")
    assert done.kind == "arrived"
    after = h.driver.state()
    assert after is not None and math.dist((after.x, after.y), (before.x, before.y)) < h.tolerance_m


def check_arm_dwell(h: Harness) -> None:
    s0 = h.driver.state()
    assert s0 is not None
    h.driver.pick(2, cmd_id="conf-pick-1")
    done = h.await_completion("conf-pick-1")
    assert done.kind == "done"
    lo, hi = h.dwell_per_piece_s
    took = done.t - s0.t
    assert 2 * lo - 0.5 <= took <= 2 * hi + 2.0, f"two pieces took {took:.2f} s"
    state = h.driver.state()
    assert state is not None and math.dist((state.x, state.y), (s0.x, s0.y)) < h.tolerance_m  # held still
    h.driver.place(2, cmd_id="conf-place-1")
    assert h.await_completion("conf-place-1").kind == "done"


def check_job_with_stops(h: Harness) -> None:
    """A job with stops as the executor drives it (``roles/jobsteps.py``): pick here, drive on
    loaded, pick there, drive back, place everything; each command completes once, in turn,
    and the load the driver reports follows the arm."""
    here = h.driver.state()
    assert here is not None
    there = h.start if math.dist((here.x, here.y), h.reachable) < h.tolerance_m else h.reachable
    steps: list[tuple[str, int, tuple[float, float] | None]] = [
        ("pick", 1, None), ("goto", 0, there), ("pick", 1, None), ("goto", 0, (here.x, here.y)), ("place", 2, None)]
    for k, (action, pieces, point) in enumerate(steps):
        cmd_id = f"conf-stops-{k}"
        if action == "goto":
            assert point is not None  # every goto step has its point
            h.driver.goto(*point, cmd_id=cmd_id)
            assert h.await_completion(cmd_id).kind == "arrived"
            h.wait(0.2)
            state = h.driver.state()
            assert state is not None and math.dist((state.x, state.y), point) < h.tolerance_m, (k, state)
        else:
            getattr(h.driver, action)(pieces, cmd_id=cmd_id)
            assert h.await_completion(cmd_id).kind == "done", k
            h.wait(0.2)
            state = h.driver.state()
            assert state is not None
            expected = {0: 1, 2: 2, 4: 0}[k]
            assert state.load == expected, f"load {state.load} after step {k} ({action}), expected {expected}"


def check_cancel_stops(h: Harness) -> None:
    h.driver.goto(*h.start, cmd_id="conf-goto-2")
    h.wait(0.3)
    h.driver.cancel()
    h.wait(1.0)
    s1 = h.driver.state()
    h.wait(1.0)
    s2 = h.driver.state()
    assert s1 is not None and s2 is not None
    assert math.dist((s1.x, s1.y), (s2.x, s2.y)) < 0.3, "still moving after cancel"
    assert s2.mode == "idle"


CHECKS: list[Callable[[Harness], None]] = [check_reports_state, check_goto_arrives, check_repeated_command_runs_once,
                                           check_arm_dwell, check_job_with_stops, check_cancel_stops]


def run_all(h: Harness) -> None:
    """Every check, in order (they build on each other's robot pose)."""
    for check in CHECKS:
        check(h)
