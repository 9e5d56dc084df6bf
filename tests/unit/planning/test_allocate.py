"""The allocators on the paper's scenarios: the figures section 4.2 reports."""

import numpy as np
import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.agent.planning.allocate import (
    allocate_contract_net,
    allocate_improved,
    allocate_traditional_auction,
)
from tendernet.agent.planning.problem import problem_from_arrays


def test_traditional_auction_reproduces_fig10a(fig10):
    plan, _, _ = plan_instance(fig10, "auction")
    assert plan.total_distance == pytest.approx(69.99, abs=0.01)  # paper: 69.84


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_paper_procedure_reaches_fig10b(fig10, seed):
    plan, _, _ = plan_instance(fig10, "aga-cnp", seed, PlanOptions(paper_only=True))
    assert plan.total_distance <= 46.4  # paper: 46.64; proven optimum 46.198


def test_default_aga_cnp_on_fig10(fig10):
    plan, _, _ = plan_instance(fig10, "aga-cnp", 0)
    assert plan.total_distance <= 46.2


def test_fig11_wave_two_gives_task_30_to_robot1():
    plan, alloc, _ = plan_instance(load_instance("paper-fig11"), "aga-cnp", 0, PlanOptions(paper_only=True))
    assert "30" in plan.routes["Robot1"]
    assert len(alloc.waves) == 3


def test_waves_after_allocated_keep_the_executing_task_first():
    # wave 0: one task each; wave 1 arrives while they execute it
    starts = np.array([[0.0, 0.0], [10.0, 0.0]])
    points = np.array([[1.0, 0.0], [9.0, 0.0], [0.5, 0.0], [9.5, 0.0], [2.0, 0.0]])
    prob = problem_from_arrays(starts, points, wave=np.array([0, 0, 1, 1, 1]))
    alloc = allocate_improved(prob, np.random.default_rng(0))
    first = {r[0] for r in alloc.routes if r}
    # tasks 0 and 1 (nodes 2, 3) were being executed: still first, even though wave-1
    # tasks 2 and 3 lie between the robots and them
    assert first == {2, 3}


def test_waves_after_completed_never_reorder_done_tasks():
    starts = np.array([[0.0, 0.0]])
    points = np.array([[5.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    prob = problem_from_arrays(starts, points, wave=np.array([0, 1, 1]), waves_after="completed")
    alloc = allocate_improved(prob, np.random.default_rng(0))
    assert alloc.routes[0][0] == 1  # task 0 was done before wave 1 was released
    assert sorted(alloc.routes[0]) == [1, 2, 3]


def test_sec41_capabilities_and_credit():
    inst = load_instance("paper-sec41")
    kinds = {t.id: t.kind for t in inst.tasks}
    for method in ("cnp", "aga-cnp"):
        plan, alloc, problem = plan_instance(inst, method, 0)
        for rid, route in plan.routes.items():
            for tid in route:
                if rid.startswith("qiz"):
                    assert kinds[tid] != "load", (method, rid, tid)
                else:
                    assert kinds[tid] != "unload", (method, rid, tid)
        # feedback (7): every robot that completed a wave-0 move task earned xi for it
        credit = alloc.credit.as_dict(problem.robot_ids)
        assert max(c.get("move", 5.0) for c in credit.values()) > 5.0


def test_cnp_round_one_matches_section_412():
    """Round one as section 4.1.2 narrates it: moves to the nearest idle robots, job05 to
    qim02 (the only idle loader), job06 to qim03, job08 to qiz02."""
    plan, _, _ = plan_instance(load_instance("paper-sec41"), "cnp", 0)
    holder = {tid: rid for rid, route in plan.routes.items() for tid in route}
    assert holder["job01"] == "qim01"
    assert holder["job02"] == "qiz01"
    assert holder["job03"] == "qiz02"
    assert holder["job04"] == "qim03"
    assert holder["job05"] == "qim02"
    assert holder["job06"] == "qim03"
    assert holder["job08"] == "qiz02"


@pytest.mark.parametrize("allocator", ["aga-cnp", "cnp", "auction"])
def test_tasks_nobody_can_do_are_reported_unassigned(allocator):
    prob = problem_from_arrays(np.zeros((2, 2)), np.ones((3, 2)),
                               capable_mask=np.array([[True, False, True], [True, False, False]]))
    run = {"aga-cnp": lambda: allocate_improved(prob, np.random.default_rng(0)),
           "cnp": lambda: allocate_contract_net(prob),
           "auction": lambda: allocate_traditional_auction(prob)}[allocator]
    alloc = run()
    assert alloc.unassigned == [1]
    assert sorted(n for r in alloc.routes for n in r) == [2, 4]
    assert 4 in alloc.routes[0]  # task 2: only robot 0 is capable (4)
