"""How far the makespan improvement step gets within a budget, from the runtime's auction.

Runs the auction as a fleet does by default (10 awards per round, cheapest-insertion
prices) in-process on ``random_instance(ROBOTS, TASKS, 1)``, then the improvement search
with the runtime's round budget stopped after each wall budget given, and prints the
makespan against the planner's default plan.  Usage::

    python tests/benchmarks/anytime_search.py [ROBOTS TASKS [BUDGET_S ...]]
    python tests/benchmarks/anytime_search.py 10 200 1 2 3 5 10
"""

from __future__ import annotations

import sys
import time

import numpy as np

from tendernet.agent.catalog import random_instance
from tendernet.agent.planner import PlanOptions, credit_params, ga_params, plan_instance, problem_from_instance
from tendernet.agent.planning.allocate import allocate_improved
from tendernet.agent.planning.auction import AuctionParams
from tendernet.agent.planning.polish import polish_routes
from tendernet.agent.planning.problem import Problem
from tendernet.agent.planning.route import completion_time, route_cost


def makespan(p: Problem, pending: list[list[int]]) -> float:
    return max(completion_time(route_cost(p.dist, i, np.asarray(r, dtype=np.intp)), float(p.speed[i]),
                               float(p.service[np.asarray(r, dtype=np.intp) - p.n_robots].sum()))
               for i, r in enumerate(pending))


def main(argv: list[str]) -> None:
    robots, tasks = (int(argv[0]), int(argv[1])) if len(argv) >= 2 else (10, 200)
    budgets = [float(a) for a in argv[2:]] or [1.0, 2.0, 3.0, 5.0]
    inst = random_instance(robots, tasks, 1)
    reference = plan_instance(inst, "aga-cnp", 1, PlanOptions(objective="makespan"))[0].makespan_s
    p = problem_from_instance(inst)
    alloc = allocate_improved(p, np.random.default_rng(1), ga_params("aga-cnp", PlanOptions(generations=0)),
                              AuctionParams(awards_per_round=10, price_top_k=8), credit_params(inst),
                              polish=False, objective="makespan")
    pending = [[x for x in r if x >= p.n_robots] for r in alloc.routes]
    print(f"{robots} x {tasks}: the planner's plan {reference:.3f}; the auction's {makespan(p, pending):.3f}")
    for budget in budgets:
        end = time.monotonic() + budget
        t0 = time.perf_counter()
        new = polish_routes(p.dist, list(range(p.n_robots)), [np.asarray(r, dtype=np.intp) for r in pending],
                            p.capable, p.n_robots, np.random.default_rng(1),
                            retender_rounds=int(min(400, 40 + 2 * tasks)), objective="makespan", speed=p.speed,
                            service=p.service, offset=np.zeros(p.n_robots), internal=p.internal,
                            stop=lambda end=end: time.monotonic() >= end)
        m = makespan(p, new)
        print(f"budget {budget:5.1f} s: {time.perf_counter() - t0:5.2f} s, makespan {m:.3f} "
              f"({m / reference - 1:+.2%} vs the planner's)")


if __name__ == "__main__":
    main(sys.argv[1:])
