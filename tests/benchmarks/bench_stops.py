"""Plans of jobs with stops: aga-cnp against OR-Tools on the same asymmetric problem (issue 11).

    python tests/benchmarks/bench_stops.py [--sizes 3x12,4x40] [--ortools-s 5] [--layout paper-warehouse]

Random pick-by-order instances: each job picks at 1-5 points of the storage area
(5-8 s of arm work per piece, 1-3 pieces a point) and ends at a drop-off point of the
picking area, as an order job does (its stops fixed, in the order generated).  For each
size it prints, per objective, aga-cnp's makespan and total distance, its wall time,
OR-Tools' (guided local search, same time limit per instance) and the gap, plus the
physical lower bound of the makespan (every job's internal route at the fastest speed
and its dwell, shared over the robots).
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from tendernet.agent.bench import ortools_ref
from tendernet.agent.planner import PlanOptions, plan_instance, problem_from_instance, route_lengths, route_times
from tendernet.protocol.instance import Instance, Robot, Task
from tendernet.protocol.types import Stop


def _free(rng: np.random.Generator, layout: str | None, lo: tuple[float, float], hi: tuple[float, float]):
    boxes = np.zeros((0, 4))
    if layout:
        from tendernet.sim2d.layout import load_layout

        boxes = load_layout(layout).boxes()
    while True:
        p = rng.uniform(lo, hi)
        if not ((p[0] > boxes[:, 0] - 0.3) & (p[0] < boxes[:, 2] + 0.3) & (p[1] > boxes[:, 1] - 0.3)
                & (p[1] < boxes[:, 3] + 0.3)).any():
            return round(float(p[0]), 2), round(float(p[1]), 2)


def stop_instance(n: int, m: int, seed: int, layout: str | None = None) -> Instance:
    rng = np.random.default_rng(seed)
    store, pick = ((2.0, 9.0), (52.0, 36.0)), ((31.0, 2.0), (51.0, 6.0))  # paper-warehouse's zones
    robots = [Robot(id=f"R{k}", start=(5.0 + 2.0 * k, 41.0), speed=1.5) for k in range(n)]
    tasks = []
    for j in range(m):
        k = int(rng.integers(1, 6))
        pieces = rng.integers(1, 4, k)
        pts = [_free(rng, layout, *store) for _ in range(k)]
        dwell = [float(rng.uniform(5, 8, p).sum()) for p in pieces]
        stops = [Stop(at=pts[i], service_s=dwell[i], pieces=int(pieces[i])) for i in range(1, k)]
        stops.append(Stop(at=_free(rng, layout, *pick), service_s=float(rng.uniform(5, 8, int(pieces.sum())).sum())))
        tasks.append(Task(id=f"o{j}", kind="pick", at=pts[0], service_s=dwell[0], stops=stops))
    return Instance(name=f"stops-{n}x{m}-s{seed}", robots=robots, tasks=tasks, layout=layout or "")


def lower_bound(inst: Instance) -> float:
    problem = problem_from_instance(inst)
    internal = problem.internal if problem.internal is not None else np.zeros(problem.dist.shape[0])
    work = internal[problem.n_robots:].sum() / problem.speed.max() + problem.service.sum()
    return float(work / problem.n_robots)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", default="3x12,4x40")
    ap.add_argument("--ortools-s", type=float, default=5.0)
    ap.add_argument("--layout", default="")
    ap.add_argument("--seed", type=int, default=1)
    args = ap.parse_args()
    print(f"{'instance':24} {'objective':9} {'aga makespan':>12} {'aga total':>10} {'wall':>6} "
          f"{'ortools ms':>10} {'ortools tot':>11} {'gap ms':>7} {'gap tot':>7} {'bound':>7}")
    for size in args.sizes.split(","):
        n, m = (int(x) for x in size.split("x"))
        inst = stop_instance(n, m, args.seed, args.layout or None)
        bound = lower_bound(inst)
        problem = problem_from_instance(inst)
        for objective in ("makespan", "distance"):
            t0 = time.perf_counter()
            plan, _, _ = plan_instance(inst, "aga-cnp", args.seed, PlanOptions(objective=objective))
            wall = time.perf_counter() - t0
            ref = ortools_ref.solve(problem, args.ortools_s, objective) if ortools_ref.available() else None
            if ref is not None:
                ref_ms = float(route_times(problem, ref).max())
                ref_tot = float(route_lengths(problem, ref).sum())
                gap_ms, gap_tot = plan.makespan_s / ref_ms - 1, plan.total_distance / ref_tot - 1
                gaps = f"{100 * gap_ms:+6.2f}% {100 * gap_tot:+6.2f}%"
            else:
                ref_ms = ref_tot = float("nan")
                gaps = "     -       -"
            print(f"{inst.name:24} {objective:9} {plan.makespan_s:12.1f} {plan.total_distance:10.1f} {wall:6.2f} "
                  f"{ref_ms:10.1f} {ref_tot:11.1f} {gaps} {bound:7.1f}", flush=True)


if __name__ == "__main__":
    main()
