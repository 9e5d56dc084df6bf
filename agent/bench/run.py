"""``tendernet bench``: quality, speed and memory of every method on seeded instances.

For each instance it prints total distance, makespan and wall time per method and, where
OR-Tools is installed (the ``bench`` extra), the gap of each total to OR-Tools routing
run in the same process with a fixed time limit.  Memory is the peak of Python-tracked
allocations (numpy included) of one aga-cnp run, measured in a separate pass so the
tracing does not slow the timed runs.
"""

from __future__ import annotations

import time
import tracemalloc
from dataclasses import asdict, dataclass

from tendernet.agent.bench import ortools_ref
from tendernet.agent.catalog import random_instance
from tendernet.agent.planner import PlanOptions, plan_instance, problem_from_instance, route_lengths

SIZES = [(3, 24), (4, 40), (10, 200), (20, 400)]
METRICS = ["euclidean", "manhattan"]
VARIANTS = [("aga-cnp", False), ("aga-cnp", True), ("sga-cnp", False), ("auction", False), ("cnp", False)]
PAPER_ONLY_MAX_TASKS = 200  # the un-pruned paper procedure is minutes beyond this; --full runs it


@dataclass
class Row:
    instance: str
    method: str
    total_distance: float | None
    makespan: float | None
    wall_s: float | None
    gap_to_ortools: float | None = None
    note: str = ""


def _label(method: str, paper_only: bool) -> str:
    return f"{method}+paper-only" if paper_only else method


def run_bench(sizes=None, metrics=None, seed: int = 1, ortools_s: float = 10.0, full: bool = False,
              step=lambda: None, with_ortools: bool = True) -> tuple[list[Row], dict[str, float]]:
    """Returns the rows and the peak traced memory (MiB) of aga-cnp per instance."""
    rows: list[Row] = []
    memory: dict[str, float] = {}
    use_ortools = with_ortools and ortools_ref.available()
    for n, m in sizes or SIZES:
        for metric in metrics or METRICS:
            inst = random_instance(n, m, seed, metric)
            ref_total = None
            if use_ortools:
                problem = problem_from_instance(inst)
                t0 = time.perf_counter()
                ref = ortools_ref.solve(problem, ortools_s)
                wall = time.perf_counter() - t0
                if ref is not None:
                    ref_total = float(route_lengths(problem, ref).sum())
                    lengths = route_lengths(problem, ref)
                    rows.append(Row(inst.name, f"ortools ({ortools_s:g}s GLS)", ref_total,
                                    float(lengths.max()), wall, 0.0))
            step()
            for method, paper_only in VARIANTS:
                label = _label(method, paper_only)
                slow = method == "sga-cnp" or paper_only
                if slow and m > PAPER_ONLY_MAX_TASKS and not full:
                    rows.append(Row(inst.name, label, None, None, None, note="skipped (--full)"))
                    step()
                    continue
                plan, _, _ = plan_instance(inst, method, seed, PlanOptions(paper_only=paper_only))
                gap = None if ref_total is None else plan.total_distance / ref_total - 1.0
                rows.append(Row(inst.name, label, plan.total_distance, plan.makespan, plan.wall_s, gap))
                step()
            tracemalloc.start()
            plan_instance(inst, "aga-cnp", seed)
            memory[inst.name] = tracemalloc.get_traced_memory()[1] / 2**20
            tracemalloc.stop()
    return rows, memory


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
    """The lines under the table: mean gaps to OR-Tools and peak memory."""
    lines = []
    for label, method in (("aga-cnp mean gap to OR-Tools", "aga-cnp"),
                          ("aga-cnp --paper-only mean gap", "aga-cnp+paper-only")):
        gaps = [r.gap_to_ortools for r in rows if r.method == method and r.gap_to_ortools is not None]
        if gaps:
            lines.append(f"{label}: {sum(gaps) / len(gaps):+.2%} over {len(gaps)} instances")
    lines += [f"peak traced memory, aga-cnp on {name}: {mib:.1f} MiB" for name, mib in memory.items()]
    return lines
