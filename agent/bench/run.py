"""``tendernet bench``: quality, speed and memory of every method on seeded instances.

For each instance it prints total distance, makespan and wall time per method and, where
OR-Tools is installed (the ``bench`` extra), the gap of each total distance to OR-Tools
routing minimising the distance and of each makespan (completion time) to OR-Tools
minimising the makespan, both run in the same process with a fixed time limit.  Memory is the peak of Python-tracked
allocations (numpy included) of one aga-cnp run, measured in a separate pass so the
tracing does not slow the timed runs.
"""

from __future__ import annotations

import time
import tracemalloc
from dataclasses import asdict, dataclass

from tendernet.agent.bench import ortools_ref
from tendernet.agent.catalog import random_instance
from tendernet.agent.planner import PlanOptions, plan_instance, problem_from_instance, route_lengths, route_times
from tendernet.agent.planning.objective import OBJECTIVES

SIZES = [(3, 24), (4, 40), (10, 200), (20, 400)]
METRICS = ["euclidean", "manhattan"]
VARIANTS = [("aga-cnp", False), ("aga-cnp", True), ("sga-cnp", False), ("auction", False), ("cnp", False)]
PAPER_ONLY_MAX_TASKS = 200  # the un-pruned paper procedure is minutes beyond this; --full runs it


@dataclass
class Row:
    instance: str
    method: str
    total_distance: float | None
    makespan: float | None  # the longest route's length, as in the plan format
    wall_s: float | None
    gap_to_ortools: float | None = None  # total distance vs OR-Tools minimising distance
    note: str = ""
    objective: str = ""  # what the row's plan minimised
    makespan_s: float | None = None  # latest completion time (travel at speed + service)
    makespan_gap: float | None = None  # makespan_s vs OR-Tools minimising the makespan


def _label(method: str, paper_only: bool) -> str:
    return f"{method}+paper-only" if paper_only else method


def run_bench(sizes=None, metrics=None, seed: int = 1, ortools_s: float = 10.0, full: bool = False,
              step=lambda: None, with_ortools: bool = True,
              objectives: tuple[str, ...] = OBJECTIVES) -> tuple[list[Row], dict[str, float]]:
    """Returns the rows and the peak traced memory (MiB) of aga-cnp per instance.

    ``aga-cnp`` runs once per objective in ``objectives``; the paper's procedures run once,
    for the distance when it is asked for (they reproduce section 4.2), else the makespan.
    OR-Tools runs once per objective, in the same process, ``ortools_s`` each.
    """
    rows: list[Row] = []
    memory: dict[str, float] = {}
    use_ortools = with_ortools and ortools_ref.available()
    other = "distance" if "distance" in objectives else objectives[0]
    for n, m in sizes or SIZES:
        for metric in metrics or METRICS:
            inst = random_instance(n, m, seed, metric)
            refs: dict[str, float] = {}
            if use_ortools:
                problem = problem_from_instance(inst)
                for objective in objectives:
                    t0 = time.perf_counter()
                    ref = ortools_ref.solve(problem, ortools_s, objective)
                    wall = time.perf_counter() - t0
                    if ref is None:
                        continue
                    lengths = route_lengths(problem, ref)
                    span = float(route_times(problem, ref).max(initial=0.0))
                    refs[objective] = float(lengths.sum()) if objective == "distance" else span
                    rows.append(Row(inst.name, f"ortools ({ortools_s:g}s GLS)", float(lengths.sum()),
                                    float(lengths.max()), wall, objective=objective, makespan_s=span))
                    step()
            for row in rows[-len(refs):] if refs else []:  # each reference's gap to the other
                row.gap_to_ortools = _gap(row.total_distance, refs.get("distance"))
                row.makespan_gap = _gap(row.makespan_s, refs.get("makespan"))
            for method, paper_only in VARIANTS:
                label = _label(method, paper_only)
                slow = method == "sga-cnp" or paper_only
                runs = objectives if (method, paper_only) == ("aga-cnp", False) else (other,)
                for objective in runs:
                    if slow and m > PAPER_ONLY_MAX_TASKS and not full:
                        rows.append(Row(inst.name, label, None, None, None, note="skipped (--full)"))
                        step()
                        continue
                    plan, _, _ = plan_instance(inst, method, seed, PlanOptions(paper_only=paper_only,
                                                                               objective=objective))
                    rows.append(Row(inst.name, label, plan.total_distance, plan.makespan, plan.wall_s,
                                    _gap(plan.total_distance, refs.get("distance")), objective=plan.objective,
                                    makespan_s=plan.makespan_s, makespan_gap=_gap(plan.makespan_s,
                                                                                  refs.get("makespan"))))
                    step()
            tracemalloc.start()
            plan_instance(inst, "aga-cnp", seed, PlanOptions(objective=objectives[0]))
            memory[inst.name] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
    return rows, memory


def steps(sizes, metrics, objectives: tuple[str, ...], with_ortools: bool) -> int:
    """Progress steps :func:`run_bench` takes."""
    per = (len(objectives) if with_ortools else 0) + len(objectives) + len(VARIANTS) - 1
    return len(sizes) * len(metrics) * per


def _gap(value: float | None, ref: float | None) -> float | None:
    return None if value is None or not ref else value / ref - 1.0


def rows_as_dicts(rows: list[Row]) -> list[dict]:
    return [asdict(r) for r in rows]


def parse_sizes(text: str) -> list[tuple[int, int]]:
    """``"3x24,10x200"`` -> [(3, 24), (10, 200)]; ValueError names what is wrong."""
    try:
        sizes = [tuple(int(v) for v in s.lower().split("x")) for s in text.split(",")]
    except ValueError:
        sizes = []
    if not sizes or any(len(s) != 2 or min(s) < 1 for s in sizes):
        raise ValueError(f"expected RxT,RxT... e.g. 3x24,10x200; got {text!r}")
    return sizes  # type: ignore[return-value]


def summary(rows: list[Row], memory: dict[str, float]) -> list[str]:
    """The lines under the table: gaps to OR-Tools, what each objective costs in the other, memory."""
    lines = []

    def mean(xs: list[float]) -> float:
        return sum(xs) / len(xs)

    for label, method, objective, field in (
            ("aga-cnp (makespan): makespan gap to OR-Tools (makespan)", "aga-cnp", "makespan", "makespan_gap"),
            ("aga-cnp (distance): distance gap to OR-Tools (distance)", "aga-cnp", "distance", "gap_to_ortools"),
            ("aga-cnp --paper-only: distance gap to OR-Tools (distance)", "aga-cnp+paper-only", "distance",
             "gap_to_ortools")):
        gaps = [getattr(r, field) for r in rows if r.method == method and r.objective == objective
                and getattr(r, field) is not None]
        if gaps:
            lines.append(f"{label}: mean {mean(gaps):+.2%}, worst {max(gaps):+.2%} over {len(gaps)} instances")
    by = {(r.instance, r.objective): r for r in rows if r.method == "aga-cnp" and r.total_distance is not None}
    pairs = [(by[(i, "makespan")], by[(i, "distance")]) for i, o in by if o == "makespan" and (i, "distance") in by]
    if pairs:
        extra = [a.total_distance / b.total_distance - 1.0 for a, b in pairs
                 if a.total_distance is not None and b.total_distance is not None]  # all: `by` keeps only those
        sooner = [b.makespan_s / a.makespan_s for a, b in pairs if a.makespan_s and b.makespan_s is not None]
        lines.append(f"aga-cnp (makespan) vs (distance): {mean(extra):+.2%} total distance (worst {max(extra):+.2%}),"
                     f" finishes {mean(sooner):.2f}x sooner on average")
        for objective in ("makespan", "distance"):
            walls = [r.wall_s for r in by.values() if r.objective == objective and r.wall_s is not None]
            if walls:
                lines.append(f"aga-cnp ({objective}) wall: mean {mean(walls):.2f} s, max {max(walls):.2f} s")
    lines += [f"peak traced memory, aga-cnp on {name}: {mib:.1f} MiB" for name, mib in memory.items()]
    return lines
