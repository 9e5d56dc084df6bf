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
