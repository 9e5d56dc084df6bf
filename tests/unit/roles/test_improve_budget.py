"""The improvement step's search under a budget: it stops re-tendering when told, keeping the best so far."""

from __future__ import annotations

import numpy as np
import pytest

import tendernet.agent.planning.polish as polish
from tendernet.agent.roles.improve import search_routes, transfer_search, transfers_of
from tests.unit.runtime.test_improve_off_loop import _fleet_lists


@pytest.mark.parametrize("objective, retender", [("makespan", "_retender_makespan"), ("distance", "_retender")])
def test_a_stop_that_holds_ends_the_re_tenders_and_the_descent_s_plan_is_kept(monkeypatch, objective, retender):
    caps, lists = _fleet_lists()
    search = transfer_search("o", caps, lists, "euclidean", objective=objective)
    assert search is not None
    calls: list[int] = []
    real = getattr(polish, retender)
    monkeypatch.setattr(polish, retender, lambda *a, **k: calls.append(1) or real(*a, **k))
    unbounded = search_routes(search, np.random.default_rng(1))
    assert len(calls) > 10
    calls.clear()
    stopped = search_routes(search, np.random.default_rng(1), stop=lambda: True)
    assert calls == []
    # still a valid improvement of the round-robin lists the fixture deals: the descent's
    assert sorted(n for r in stopped for n in r) == sorted(n for r in unbounded for n in r)
    assert transfers_of(search, stopped)


def test_a_stop_after_some_re_tenders_keeps_the_best_found():
    caps, lists = _fleet_lists()
    search = transfer_search("o", caps, lists, "euclidean", objective="makespan")
    assert search is not None
    ticks = iter(range(10_000))
    routes = search_routes(search, np.random.default_rng(1), stop=lambda: next(ticks) >= 5)
    assert next(ticks) == 6  # asked once per re-tender: five ran
    assert sorted(n for r in routes for n in r) == sorted(n for r in search.current for n in r)


class _Ticks:
    """A clock that moves ``step`` each time it is read."""

    def __init__(self, step: float) -> None:
        self.t, self.step = 0.0, step

    def __call__(self) -> float:
        self.t += self.step
        return self.t


@pytest.mark.parametrize("cpu_step, wall_step, re_tenders", [(1.0, 0.0, 1), (0.0, 1.0, 3)])
def test_the_worker_s_budget_is_processor_time_and_the_wall_bounds_it_at_twice(monkeypatch, cpu_step, wall_step,
                                                                              re_tenders):
    """A loaded machine leaves the search a fraction of a core: it counts what it got, up to
    twice its budget of wall time (before, the wall budget alone: 30.73-32.30 at 10 x 200)."""
    from tendernet.agent.runtime.improver import run_search

    caps, lists = _fleet_lists()
    search = transfer_search("o", caps, lists, "euclidean", objective="makespan")
    assert search is not None
    asked: list[int] = []
    real = polish._retender_makespan
    monkeypatch.setattr(polish, "_retender_makespan", lambda *a, **k: asked.append(1) or real(*a, **k))
    cpu, wall = _Ticks(cpu_step), _Ticks(wall_step)
    run_search(search, 1, 2.0, clock=wall, cpu=cpu)
    # budget 2 from the first readings (1 and 0): the processor clock reaches it at the second
    # stop check; the wall's cap of 4 (from 1 to 5) at the fourth
    assert len(asked) == re_tenders
