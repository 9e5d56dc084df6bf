"""The paper's section 4.2 experiments: each writes PNGs and a JSON of its numbers.

``fig7``   total cost vs population size, AGA vs SGA (4 robots x 40 random tasks);
``fig8-9`` route maps at population 30 and 300, SGA (a) vs AGA (b);
``fig10``  traditional auction vs the improved auction on ``paper-fig10``;
``fig11``  three dynamic waves on ``paper-fig11``, one map per wave.

They run the paper's procedure (``paper_only``) for the paper's objective, the total
distance (``objective="distance"``), since they reproduce its figures; the JSON also
gives the polished aga-cnp (for the distance too) where it is comparable.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np

from tendernet.agent import plots
from tendernet.agent.catalog import load_instance, random_instance
from tendernet.agent.planner import PlanOptions, ga_params, plan_instance, route_lengths
from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.ga import order_tasks
from tendernet.agent.reporting import progress_bar, write_json
from tendernet.agent.warehouse import experiment as warehouse

FIG7_POPULATIONS = [5, 10, 20, 30, 40, 50, 60, 100, 200, 250, 300]
FIG7_INSTANCE_SEED = 7
PAPER = PlanOptions(paper_only=True, objective="distance")  # the paper's objective (2): total distance


def parse_populations(text: str) -> list[int]:
    """fig7's ``--populations "5,10,20"``; ValueError names what is wrong."""
    try:
        pops = [int(p) for p in text.split(",") if p.strip()]
    except ValueError:
        raise ValueError(f"not a list of integers: {text!r}") from None
    if not pops or min(pops) < 2:
        raise ValueError("population sizes must be >= 2")
    return pops


FIG7_LISTS = 40  # panel (b): 10 fleets of 4 robots with 10 tasks each, as in 4 x 40


def _random_lists(seed: int = FIG7_INSTANCE_SEED, lists: int = FIG7_LISTS, length: int = 10):
    """Random task lists on the paper's 20 x 10 scene, one start each: (dist, starts, genes)."""
    rng = np.random.default_rng(seed)
    pts = rng.random((lists, length + 1, 2)) * (20.0, 10.0)
    dist = distance_matrix(pts.reshape(-1, 2))
    starts = np.arange(lists) * (length + 1)
    genes = starts[:, None] + 1 + np.arange(length)[None, :]
    return dist, starts, genes


def fig7(out: Path, seeds: int = 5, populations: list[int] | None = None, quiet: bool = False) -> dict:
    """Total cost vs population size for AGA-CNP and SGA-CNP; mean and spread over GA seeds.

    Panel (a) is the paper's experiment: the whole auction at each population size.
    Panel (b) isolates what the population size acts on, the GA ordering a robot's list:
    40 random 10-task lists ordered from scratch, reported per fleet of 4 (the sum of 4
    lists, the scale of panel (a)).  Panel (a) mixes in the auction's own path
    dependence (one different award early changes every later round), panel (b) does not.
    """
    pops = populations or FIG7_POPULATIONS
    inst = random_instance(4, 40, FIG7_INSTANCE_SEED)
    names = (("SGA-CNP", "sga-cnp"), ("AGA-CNP", "aga-cnp"))
    auction = {name: np.zeros((seeds, len(pops))) for name, _ in names}
    ordering = {name: np.zeros((seeds, len(pops))) for name, _ in names}
    dist, starts, genes = _random_lists()
    with progress_bar("fig7: population sweep", 2 * seeds * len(pops), quiet) as step:
        for k, pop in enumerate(pops):
            for s in range(seeds):
                for name, method in names:
                    opts = PlanOptions(paper_only=True, population=pop, objective="distance")
                    plan, _, _ = plan_instance(inst, method, seed=s, options=opts)
                    auction[name][s, k] = plan.total_distance
                    res = order_tasks(dist, starts, genes, np.random.default_rng(s), ga_params(method, opts))
                    ordering[name][s, k] = res.costs.sum() / (FIG7_LISTS / 4)
                    step()
    plots.save_cost_curves(
        out / "fig7.png", pops,
        [(auction, f"(a) whole auction, {inst.name}"),
         (ordering, "(b) GA alone: 40 random 10-task lists, per fleet of 4")],
        "population size", "total distance (loss)", f"Fig. 7: total cost vs population size ({seeds} seeds)")

    def stats(curves: dict[str, np.ndarray]) -> dict:
        return {name: {"mean": v.mean(axis=0).round(4).tolist(), "std": v.std(axis=0).round(4).tolist(),
                       "min": v.min(axis=0).round(4).tolist(), "max": v.max(axis=0).round(4).tolist()}
                for name, v in curves.items()}

    data = {
        "instance": inst.name, "populations": pops, "seeds": seeds,
        "auction": stats(auction), "ordering": stats(ordering),
        "paper": {"pop30": {"SGA": 107.8, "AGA": 89.32}, "pop300": {"SGA": 84.08, "AGA": 75.62}},
    }
    write_json(out, "fig7", data)
    return data


def fig8_9(out: Path, seed: int = 0, quiet: bool = False) -> dict:
    """Route maps at population 30 (Fig. 8) and 300 (Fig. 9): (a) SGA, (b) AGA."""
    inst = random_instance(4, 40, FIG7_INSTANCE_SEED)
    data: dict = {"instance": inst.name, "seed": seed}
    with progress_bar("fig8-9: route maps", 4, quiet) as step:
        for fig, pop in (("fig8", 30), ("fig9", 300)):
            panels, entry = [], {}
            for label, method in (("(a) SGA-CNP", "sga-cnp"), ("(b) AGA-CNP", "aga-cnp")):
                plan, alloc, problem = plan_instance(
                    inst, method, seed, PlanOptions(paper_only=True, population=pop, objective="distance"))
                panels.append((problem, alloc.routes, f"{label}, population {pop}"))
                entry[method] = {"total_distance": plan.total_distance, "makespan": plan.makespan,
                                 "per_robot_distance": plan.per_robot_distance}
                step()
            plots.save_route_maps(out / f"{fig}.png", panels)
            data[fig] = {"population": pop, **entry}
    write_json(out, "fig8-9", data)
    return data


def fig10(out: Path, seeds: int = 10, quiet: bool = False) -> dict:
    """Traditional vs improved auction on ``paper-fig10``: totals and per-robot variance."""
    inst = load_instance("paper-fig10")
    trad, trad_alloc, problem = plan_instance(inst, "auction")
    trad_len = route_lengths(problem, trad_alloc.routes)
    improved, polished = [], []
    best = None
    with progress_bar("fig10: seeds", 2 * seeds, quiet) as step:
        for s in range(seeds):
            plan, alloc, _ = plan_instance(inst, "aga-cnp", s, PAPER)
            improved.append(plan)
            if best is None or plan.total_distance < best[0].total_distance:
                best = (plan, alloc)
            step()
            polished.append(plan_instance(inst, "aga-cnp", s, PlanOptions(objective="distance"))[0])
            step()
    assert best is not None
    best_len = route_lengths(problem, best[1].routes)
    plots.save_route_maps(out / "fig10.png", [
        (problem, trad_alloc.routes, "(a) traditional auction"),
        (problem, best[1].routes, f"(b) improved auction (AGA-CNP, seed {best[0].seed})"),
    ])
    totals = np.array([p.total_distance for p in improved])
    data = {
        "instance": inst.name,
        "traditional": {"total_distance": trad.total_distance, "variance": float(np.var(trad_len)),
                        "per_robot_distance": trad.per_robot_distance},
        "improved": {"seeds": seeds, "total_distance_min": float(totals.min()),
                     "total_distance_mean": float(totals.mean()),
                     "total_distance_max": float(totals.max()),
                     "variance_best": float(np.var(best_len)),
                     "per_robot_distance_best": best[0].per_robot_distance,
                     "wall_s_mean": float(np.mean([p.wall_s for p in improved]))},
        "polished": {"total_distance_mean": float(np.mean([p.total_distance for p in polished])),
                     "wall_s_mean": float(np.mean([p.wall_s for p in polished]))},
        "paper": {"traditional": 69.84, "traditional_variance": 38.58, "improved": 46.64,
                  "improved_variance": 0.683},
    }
    write_json(out, "fig10", data)
    return data


def fig11(out: Path, seed: int = 0, quiet: bool = False) -> dict:
    """Three waves on ``paper-fig11``: 24 tasks, then 24-29, then 30; one map per wave."""
    inst = load_instance("paper-fig11")
    with progress_bar("fig11: waves", 1, quiet) as step:
        _, alloc, problem = plan_instance(inst, "aga-cnp", seed, PAPER)
        step()
    waves = sorted(set(problem.wave.tolist()))
    panels, highlights, per_wave = [], [], []
    for w, routes in zip(waves, alloc.waves, strict=True):
        new = set(np.flatnonzero(problem.wave == w).tolist())
        label = "abc"[w] if w < 3 else str(w)
        panels.append((problem, routes, f"({label}) after wave {w}"))
        highlights.append(new)
        holder = {problem.task_ids[problem.task_of(n)]: problem.robot_ids[i]
                  for i, r in enumerate(routes) for n in r}
        per_wave.append({
            "wave": w,
            "routes": {problem.robot_ids[i]: [problem.task_ids[problem.task_of(n)] for n in r]
                       for i, r in enumerate(routes)},
            "total_distance": float(route_lengths(problem, routes).sum()),
            "new_tasks": {problem.task_ids[t]: holder[problem.task_ids[t]] for t in sorted(new)},
        })
    for w, (panel, hl) in enumerate(zip(panels, highlights, strict=True)):
        plots.save_route_maps(out / f"fig11{'abc'[w] if w < 3 else w}.png", [panel], [hl])
    data = {"instance": inst.name, "seed": seed, "waves": per_wave,
            "task_30_holder": per_wave[-1]["new_tasks"].get("30"), "paper": {"task_30_holder": "Robot1"}}
    write_json(out, "fig11", data)
    return data


def fig13(out: Path, seeds: int | None = None, quiet: bool = False) -> dict:
    """Section 4.3's Figure 13: completion time vs 50-200 orders (tendernet.agent.warehouse.experiment)."""
    return warehouse.fig13(out, seeds=warehouse.FIG13_SEEDS if seeds is None else seeds, quiet=quiet)


EXPERIMENTS: dict[str, Callable[..., dict]] = {"fig7": fig7, "fig8-9": fig8_9, "fig10": fig10, "fig11": fig11,
                                               "fig13": fig13}
