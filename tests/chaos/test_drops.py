"""Chaos: every agent drops 20 % of what it sends; every task is still awarded exactly once."""

from __future__ import annotations

import pytest

from agent.catalog import load_instance
from agent.runtime.negotiate import negotiate
from protocol.instance import check_plan

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("seed", range(10))
def test_drop_20_percent_every_task_awarded_once(seed, tmp_path):
    inst = load_instance("paper-fig10")
    plan = negotiate(inst, drop=0.2, seed=seed, timeout_s=90.0, workdir=tmp_path)
    check_plan(plan, inst)
    assert not plan.unassigned
    assert sorted(t for r in plan.routes.values() for t in r) == sorted(t.id for t in inst.tasks)
