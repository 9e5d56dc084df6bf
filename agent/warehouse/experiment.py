"""Figure 13: completion time of the warehouse's orders against their number, for AGA-CNP, SGA-CNP and the
traditional auction, with the physical lower bound.

Section 4.3: four composite robots in the ``paper-warehouse`` hall, 50 / 100 / 150 / 200
orders of 5-15 pieces (:mod:`.generate`, the same seeded orders growing: the first 50 of
a seed's 200 are its 50), pick by order (:mod:`.jobs`), each method planning the whole
set at once for the makespan (the objective of the planning issue).

The completion time is evaluated here under the job semantics of ``protocol.types.Stop``
from the plan's routes: for each robot, the approach to each job's first pick over its
speed, the job's internal route over its loaded speed (it carries the goods) and the arm's dwell at every pick and at
the station, summed along its route; the latest robot's is the plan's completion time.
It is what the planner's ``makespan_s`` is once the planner prices stops; the JSON gives
both and their largest difference (until then the planner's ignores the internal route
and the dwell after the first pick, so it is far lower, and allocations balance the
wrong cost).

The lower bound: every job's arm dwell plus its shortest internal route driven at the
robots' loaded speed, summed and shared over the robots (sum / n); at least the longest single
job.  No plan can finish earlier.

Cost: a run is dominated by the GA pricing at 200 orders; the SGA-CNP baseline re-prices
only its 8 cheapest insertions per bid (``price_top_k=8``, as aga-cnp does by default) since
re-pricing all of them took 260 s per run at 200 orders on one core; the default of 3 seeds
takes a few minutes on 2 cores.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tendernet.agent import costs
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.agent.planning.jobs import default_loaded
from tendernet.agent.reporting import progress_bar, write_json
from tendernet.agent.warehouse.catalogue import load_catalogue
from tendernet.agent.warehouse.figures import save_completion_curves
from tendernet.agent.warehouse.generate import generate_orders
from tendernet.agent.warehouse.jobs import Job, fleet_limits, lower_bound, orders_instance, orders_jobs
from tendernet.agent.warehouse.storage import DEFAULT_LAYOUT, classified_storage
from tendernet.protocol.instance import Instance, Plan, Robot

FIG13_ORDERS = (50, 100, 150, 200)
FIG13_SEEDS = 3
METHODS = (("AGA-CNP", "aga-cnp"), ("SGA-CNP", "sga-cnp"), ("traditional auction", "auction"))
PRICE_TOP_K = 8  # both GAs: see the module docstring

# deploy/fleets/paper-warehouse.toml's robots (a test keeps the two in step): Table 7's no-load and
# loaded speeds, starting in the charging area
PAPER_ROBOTS = tuple(
    Robot(id=f"CR{k + 1}", start=start, speed=1.5, speed_loaded=1.0,
          capabilities={"move": 1, "pick": 1, "payload_kg": 30, "tote_l": 8})
    for k, start in enumerate([(16.5, 39.5), (19.5, 39.5), (16.5, 42.5), (19.5, 42.5)]))


def completion_times(plan: Plan, inst: Instance, jobs: list[Job]) -> dict[str, float]:
    """Each robot's completion time under the multi-stop job semantics (``types.Stop``), from the plan's routes.

    Travel costs come from the instance's layout (the travel-cost seam), as the planner's do.
    """
    by_id = {j.task.id: j for j in jobs}
    robots = {r.id: r for r in inst.robots}
    pts = [r.start for r in inst.robots] + [j.task.at for j in jobs] + [j.task.stops[-1].at for j in jobs]
    dist = costs.travel_costs(inst.metric, inst.layout or None)(np.array(pts, dtype=np.float64))
    n, m = len(inst.robots), len(jobs)
    start_row = {r.id: k for k, r in enumerate(inst.robots)}
    at_row = {j.task.id: n + k for k, j in enumerate(jobs)}
    end_row = {j.task.id: n + m + k for k, j in enumerate(jobs)}
    out: dict[str, float] = {}
    for rid, route in plan.routes.items():
        v = robots[rid].speed
        vl = default_loaded(v, robots[rid].speed_loaded)
        here, t = start_row[rid], 0.0
        for tid in route:
            job = by_id[tid]
            t += dist[here, at_row[tid]] / v + job.route_m / vl + job.dwell_s
            here = end_row[tid]
        out[rid] = t
    return out


def fig13(out: Path, seeds: int = FIG13_SEEDS, quiet: bool = False, counts: tuple[int, ...] = FIG13_ORDERS,
          generations: int | None = None, layout: str = DEFAULT_LAYOUT) -> dict:
    """Run the experiment; writes ``fig13.png`` and ``fig13.json`` under ``out`` and returns the numbers."""
    cat = load_catalogue()
    storage = classified_storage(cat, layout)
    robots = list(PAPER_ROBOTS)
    limits = fleet_limits([r.capabilities for r in robots])
    speed = max(default_loaded(r.speed, r.speed_loaded) for r in robots)
    names = [name for name, _ in METHODS]
    completion = {name: np.zeros((seeds, len(counts))) for name in names}
    planned = {name: np.zeros((seeds, len(counts))) for name in names}
    wall = {name: np.zeros((seeds, len(counts))) for name in names}
    bound = np.zeros((seeds, len(counts)))
    n_jobs = np.zeros((seeds, len(counts)), dtype=int)
    pieces = np.zeros((seeds, len(counts)), dtype=int)
    opts = PlanOptions(generations=generations, price_top_k=PRICE_TOP_K)
    with progress_bar("fig13: orders x seeds x methods", seeds * len(counts) * len(METHODS), quiet) as step:
        for s in range(seeds):
            orders = generate_orders(cat, max(counts), np.random.default_rng(s))
            every = orders_jobs(orders, cat, storage, limits)
            for k, count in enumerate(counts):
                keep = {o.id for o in orders[:count]}
                jobs = [j for j in every if j.order in keep]
                inst = orders_instance(f"fig13-{count}-s{s}", robots, jobs, storage)
                bound[s, k] = lower_bound(jobs, len(robots), speed)
                n_jobs[s, k], pieces[s, k] = len(jobs), sum(j.pieces for j in jobs)
                for name, method in METHODS:
                    plan, _, _ = plan_instance(inst, method, seed=s, options=opts)
                    completion[name][s, k] = max(completion_times(plan, inst, jobs).values(), default=0.0)
                    planned[name][s, k] = plan.makespan_s
                    wall[name][s, k] = plan.wall_s
                    step()
    save_completion_curves(
        out / "fig13.png", list(counts), completion, bound,
        f"Fig. 13: completion time vs orders, {len(robots)} robots, {layout}, {seeds} seeds")

    def stats(v: np.ndarray) -> dict:
        return {"mean": v.mean(axis=0).round(2).tolist(), "std": v.std(axis=0).round(2).tolist(),
                "min": v.min(axis=0).round(2).tolist(), "max": v.max(axis=0).round(2).tolist()}

    gap = max(float(np.max(np.abs(completion[n] - planned[n]))) for n in names)
    data = {
        "orders": list(counts), "seeds": seeds, "robots": len(robots), "layout": layout,
        "generations": generations, "price_top_k": PRICE_TOP_K,
        "jobs": n_jobs.mean(axis=0).tolist(), "pieces": pieces.mean(axis=0).tolist(),
        "completion_s": {n: stats(completion[n]) for n in names},
        "ratio_to_bound": {n: (completion[n] / bound).mean(axis=0).round(3).tolist() for n in names},
        "lower_bound_s": stats(bound),
        "planner_makespan_s": {n: stats(planned[n]) for n in names},
        # 0 once the planner prices the jobs' stops; until then its makespan leaves out the internal routes
        "planner_vs_evaluated_max_abs_s": round(gap, 3),
        "wall_s": {n: wall[n].mean(axis=0).round(2).tolist() for n in names},
        "paper": {"AGA-CNP": {"50": 295, "200": 503}, "gap_at_200_s": 154,
                  "note": "not reachable at 5-8 s per piece: 200 orders of ~10 pieces are thousands of "
                          "seconds of arm time for 4 robots; the shape is what compares"},
    }
    write_json(out, "fig13", data)
    return data
