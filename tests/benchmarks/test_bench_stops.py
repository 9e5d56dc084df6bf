"""pytest-benchmark figure for planning jobs with stops (printed, never asserted on time)."""

from __future__ import annotations

import pytest

from tendernet.agent.planner import PlanOptions, plan_instance
from tests.benchmarks.bench_stops import lower_bound, stop_instance


@pytest.mark.parametrize("objective", ["makespan", "distance"])
def test_plan_3x12_order_jobs(benchmark, objective):
    inst = stop_instance(3, 12, seed=1)
    plan, _, _ = benchmark.pedantic(plan_instance, args=(inst, "aga-cnp", 1, PlanOptions(objective=objective)),
                                    rounds=1, iterations=1)
    assert sorted(j for r in plan.routes.values() for j in r) == sorted(t.id for t in inst.tasks)
    assert plan.makespan_s >= lower_bound(inst) - 1e-6  # no plan beats the arm's work shared out
