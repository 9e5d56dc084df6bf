"""Offline commands: ``plan``, ``examples``, ``experiment``, ``bench``."""

from __future__ import annotations

import enum
import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from tendernet.agent.cli.app import Objective, ObjectiveName, app, err, out, positive


class MethodName(enum.StrEnum):
    aga_cnp = "aga-cnp"
    sga_cnp = "sga-cnp"
    auction = "auction"
    cnp = "cnp"


class ExperimentName(enum.StrEnum):
    fig7 = "fig7"
    fig8_9 = "fig8-9"
    fig10 = "fig10"
    fig11 = "fig11"
    fig13 = "fig13"


def plan_table(result, title: str) -> Table:
    table = Table(title=title)
    for col in ("robot", "route", "distance", "time s"):
        table.add_column(col, justify="right" if col in ("distance", "time s") else "left")
    for rid, route in result.routes.items():
        table.add_row(rid, " ".join(route) or "-", f"{result.per_robot_distance[rid]:.3f}",
                      f"{result.per_robot_time_s.get(rid, 0.0):.1f}")
    return table


def plan_summary(plan) -> str:
    """The totals line under a plan: both objectives, the paper's variance, the objective used."""
    used = f"   objective {plan.objective}" if plan.objective else ""
    return (f"total distance {plan.total_distance:.3f}   makespan {plan.makespan_s:.1f} s "
            f"(longest route {plan.makespan:.3f})   variance {plan.distance_variance:.3f}{used}   "
            f"wall {plan.wall_s:.2f} s")


def print_plan_json(plan) -> None:
    from tendernet.protocol.instance import encode

    sys.stdout.write(encode(plan).decode() + "\n")


@app.command()
def plan(
    instance: Annotated[str, typer.Argument(
        help="Instance JSON file, or a shipped example name (see `tendernet examples`).")],
    method: Annotated[MethodName, typer.Option("--method", "-m", help="Allocation method.")] = MethodName.aga_cnp,
    seed: Annotated[int, typer.Option(help="Seed of the GA's random generator.")] = 0,
    as_json: Annotated[bool, typer.Option("--json", help="Print the plan in the plan JSON format.")] = False,
    plot: Annotated[Path | None, typer.Option(help="Write a route map PNG here.")] = None,
    paper_only: Annotated[bool, typer.Option(
        "--paper-only", help="The paper's procedure alone, without the improvement step.")] = False,
    population: Annotated[int | None, typer.Option(
        help="GA population (default 100, Table 6).", callback=positive)] = None,
    generations: Annotated[int | None, typer.Option(
        help="GA generations (default 50, Table 6).", callback=positive)] = None,
    objective: Objective = None,
) -> None:
    """Allocate an instance in-process and print the plan."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.planner import PlanOptions, plan_instance

    inst = load_instance(instance)
    opts = PlanOptions(paper_only=paper_only, population=population, generations=generations,
                       objective=None if objective is None else objective.value)
    result, alloc, problem = plan_instance(inst, method.value, seed, opts)
    if plot is not None:
        from tendernet.agent import plots

        plots.save_route_map(plot, problem, alloc.routes, f"{inst.name}: {result.method}, seed {seed}")
    if as_json:
        print_plan_json(result)
        return
    out.print(plan_table(result, f"{inst.name} - {result.method}, seed {seed}"))
    out.print(plan_summary(result))
    if result.unassigned:
        out.print(f"unassigned (no capable robot): {', '.join(result.unassigned)}")
    if plot is not None:
        out.print(f"route map: {plot}")


@app.command()
def examples() -> None:
    """List the instances that ship with tendernet."""
    from tendernet.agent.catalog import load_instance, shipped_names

    for name in shipped_names():
        inst = load_instance(name)
        out.print(f"{name:14s} {len(inst.robots):3d} robots {len(inst.tasks):4d} tasks  {inst.metric}")


@app.command()
def experiment(
    name: Annotated[ExperimentName, typer.Argument(help="Which of the paper's experiments.")],
    out_dir: Annotated[Path, typer.Option("--out", help="Directory for the PNGs and JSON.")] = Path("out"),
    seeds: Annotated[int | None, typer.Option(help="Seeds to average over (fig7, fig10, fig13).",
                                                  callback=positive)] = None,
    populations: Annotated[str | None, typer.Option(help="fig7: comma-separated population sizes.")] = None,
) -> None:
    """Reproduce one of the paper's section 4.2 / 4.3 experiments (PNGs + JSON)."""
    from tendernet.agent import experiments

    kwargs: dict = {}
    if seeds is not None and name.value in ("fig7", "fig10", "fig13"):
        kwargs["seeds"] = seeds
    if populations is not None:
        if name.value != "fig7":
            raise typer.BadParameter("only fig7 takes --populations", param_hint="--populations")
        try:
            kwargs["populations"] = experiments.parse_populations(populations)
        except ValueError as exc:
            raise typer.BadParameter(str(exc), param_hint="--populations") from None
    data = experiments.EXPERIMENTS[name.value](out_dir, **kwargs)
    out.print_json(json.dumps(data))
    out.print(f"wrote {out_dir}/")


@app.command()
def bench(
    sizes: Annotated[str | None, typer.Option(
        help="Comma-separated RxT sizes, e.g. 3x24,10x200 (default: 3x24,4x40,10x200,20x400).")] = None,
    metric: Annotated[list[str] | None, typer.Option(help="euclidean and/or manhattan (default both).")] = None,
    seed: Annotated[int, typer.Option(help="Seed of the instances and the GA.")] = 1,
    ortools_s: Annotated[float, typer.Option("--ortools-s", help="OR-Tools time limit per instance (s).")] = 10.0,
    no_ortools: Annotated[bool, typer.Option("--no-ortools", help="Skip the OR-Tools reference.")] = False,
    full: Annotated[bool, typer.Option(help="Also run the un-pruned paper procedure beyond 200 tasks.")] = False,
    json_out: Annotated[Path | None, typer.Option("--json", help="Also write the figures as JSON here.")] = None,
    objective: Annotated[ObjectiveName | None, typer.Option(
        "--objective", help="Run aga-cnp (and OR-Tools) for this objective only (default: both).")] = None,
) -> None:
    """Total distance, makespan and wall time of every method; the gap to OR-Tools if installed."""
    from tendernet.agent.bench import ortools_ref
    from tendernet.agent.bench.run import METRICS, SIZES, parse_sizes, rows_as_dicts, run_bench, steps, summary
    from tendernet.agent.planning.objective import OBJECTIVES
    from tendernet.agent.reporting import progress_bar

    try:
        size_list = parse_sizes(sizes) if sizes else SIZES
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--sizes") from None
    metrics = metric or METRICS
    for mname in metrics:
        if mname not in METRICS:
            raise typer.BadParameter(f"unknown metric {mname!r}", param_hint="--metric")
    if ortools_s <= 0:
        raise typer.BadParameter("must be > 0", param_hint="--ortools-s")
    if not no_ortools and not ortools_ref.available():
        err.print("OR-Tools not installed (pip install -e '.[bench]'): no gap column.")
    objectives = OBJECTIVES if objective is None else (objective.value,)
    use_ortools = not no_ortools and ortools_ref.available()
    with progress_bar("bench", steps(size_list, metrics, objectives, use_ortools)) as step:
        rows, memory = run_bench(size_list, metrics, seed, ortools_s, full, step, use_ortools, objectives)
    table = Table(title=f"tendernet bench (seed {seed})")
    for col in ("instance", "method", "objective", "total", "makespan s", "wall s", "distance gap",
                "makespan gap"):
        table.add_column(col, justify="left" if col in ("instance", "method", "objective") else "right")

    def fmt(v: float | None, f: str) -> str:
        return "-" if v is None else f.format(v)

    for r in rows:
        table.add_row(r.instance, r.method, r.objective or "-", fmt(r.total_distance, "{:.2f}"),
                      fmt(r.makespan_s, "{:.2f}"), fmt(r.wall_s, "{:.2f}"),
                      r.note or fmt(r.gap_to_ortools, "{:+.2%}"), fmt(r.makespan_gap, "{:+.2%}"))
    from rich.console import Console

    Console(width=max(out.width, 150), file=out.file).print(table)  # eight columns: not squeezed into 80
    for line in summary(rows, memory):
        out.print(line)
    if json_out is not None:
        json_out.write_text(json.dumps({"rows": rows_as_dicts(rows), "memory_mib": memory}, indent=1))
