"""Properties of every plan: each task exactly once, to a capable robot; totals recomputable."""

from __future__ import annotations

import msgspec
import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from tendernet.agent.catalog import random_instance
from tendernet.agent.planner import METHODS, PlanOptions, plan_instance
from tendernet.protocol.instance import Instance, check_plan, decode_plan, encode


def _recomputed(inst: Instance, routes: dict[str, list[str]]) -> tuple[float, float]:
    start = {r.id: r.start for r in inst.robots}
    at = {t.id: t.at for t in inst.tasks}
    lengths = []
    for rid, route in routes.items():
        pts = np.array([start[rid], *[at[t] for t in route]])
        steps = np.diff(pts, axis=0)
        if inst.metric == "manhattan":
            lengths.append(float(np.abs(steps).sum()))
        else:
            lengths.append(float(np.sqrt((steps**2).sum(axis=1)).sum()))
    return sum(lengths), max(lengths)


@given(
    n_robots=st.integers(1, 4),
    n_tasks=st.integers(0, 14),
    seed=st.integers(0, 10_000),
    metric=st.sampled_from(["euclidean", "manhattan"]),
    kinds=st.integers(1, 3),
    method=st.sampled_from(METHODS),
    paper_only=st.booleans(),
)
def test_every_plan_is_a_valid_assignment(n_robots, n_tasks, seed, metric, kinds, method, paper_only):
    inst = random_instance(n_robots, n_tasks, seed, metric, kinds=kinds)
    opts = PlanOptions(paper_only=paper_only, population=10, generations=8)
    plan, _, _ = plan_instance(inst, method, seed, opts)
    check_plan(plan, inst)  # each task exactly once, known robots and tasks
    robots = {r.id: r for r in inst.robots}
    tasks = {t.id: t for t in inst.tasks}
    for rid, route in plan.routes.items():
        for tid in route:
            req = tasks[tid].requires
            assert all(robots[rid].capabilities.get(k, 0) >= v for k, v in req.items()), (rid, tid)
    for tid in plan.unassigned:  # only tasks nobody could do
        req = tasks[tid].requires
        assert not any(all(r.capabilities.get(k, 0) >= v for k, v in req.items()) for r in inst.robots)
    total, makespan = _recomputed(inst, plan.routes)
    assert abs(total - plan.total_distance) < 1e-5
    assert abs(makespan - plan.makespan) < 1e-5 or not inst.tasks


@given(seed=st.integers(0, 1000))
def test_plan_round_trips_through_the_format(seed):
    inst = random_instance(2, 6, seed)
    plan, _, _ = plan_instance(inst, "auction", seed)
    again = decode_plan(encode(plan), inst)
    assert msgspec.structs.asdict(again) == msgspec.structs.asdict(plan)
