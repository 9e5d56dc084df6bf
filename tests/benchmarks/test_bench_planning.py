"""pytest-benchmark figures for the hot loops (printed, never asserted on time).

Run alone with ``python -m pytest tests/benchmarks --benchmark-only``; the normal test
run executes them once each as smoke tests (``--benchmark-disable`` is not needed).
"""

from __future__ import annotations

import numpy as np
import pytest

from tendernet.agent.catalog import load_instance, random_instance
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.agent.planning.auction import AuctionParams, price_pool
from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.ga import GAParams, order_tasks
from tendernet.agent.planning.problem import TaskList


@pytest.fixture(scope="module")
def pool_case():
    rng = np.random.default_rng(0)
    d = distance_matrix(rng.random((61, 2)) * 20)
    return d, np.arange(1, 11), np.arange(11, 61)


def test_ga_batch_of_24_lists(benchmark):
    rng = np.random.default_rng(1)
    d = distance_matrix(rng.random((24 * 11, 2)) * 20)
    starts = np.arange(24) * 11
    genes = starts[:, None] + 1 + np.arange(10)[None, :]
    res = benchmark.pedantic(order_tasks, args=(d, starts, genes, np.random.default_rng(0), GAParams()),
                             rounds=3, iterations=1)
    assert res.orders.shape == genes.shape


def test_price_pool_of_50_tasks(benchmark, pool_case):
    d, pending, tasks = pool_case
    pool = benchmark.pedantic(
        price_pool, args=(d, TaskList(0, pending=pending), tasks, np.zeros(tasks.size),
                          np.random.default_rng(0), GAParams(), AuctionParams()), rounds=3, iterations=1)
    assert pool.tasks.size == tasks.size


def test_plan_paper_fig10_paper_parameters(benchmark):
    inst = load_instance("paper-fig10")
    plan = benchmark.pedantic(lambda: plan_instance(inst, "aga-cnp", 0, PlanOptions(paper_only=True))[0],
                              rounds=3, iterations=1)
    assert plan.total_distance <= 46.64


@pytest.mark.slow
def test_plan_10x200(benchmark):
    inst = random_instance(10, 200, 1)
    plan = benchmark.pedantic(lambda: plan_instance(inst, "aga-cnp", 1)[0], rounds=1, iterations=1)
    assert len(plan.unassigned) == 0
