"""The ``tendernet`` command line: thin commands over the planner, experiments and bench.

Every user mistake (a bad argument, a malformed instance) ends in one line on stderr,
``tendernet: error: ...``, and exit status 2; never a traceback.
"""

from __future__ import annotations

import enum
import json
import sys
from pathlib import Path
from typing import Annotated

import msgspec
import typer
from rich.console import Console
from rich.table import Table
from tendernet.protocol.errors import TendernetError

# typer >= 0.29 vendors click; its usage errors all derive from TyperException.
_USAGE_ERRORS: tuple[type[Exception], ...] = (typer.BadParameter.__mro__[1],)  # UsageError

app = typer.Typer(
    name="tendernet",
    help="Peer-to-peer task allocation for composite warehouse robots (Dong & Yang 2025).",
    add_completion=False,
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
out = Console()
err = Console(stderr=True)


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


def _positive(value: int | None) -> int | None:
    if value is not None and value < 1:
        raise typer.BadParameter(f"must be >= 1, got {value}")
    return value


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
        help="GA population (default 100, Table 6).", callback=_positive)] = None,
    generations: Annotated[int | None, typer.Option(
        help="GA generations (default 50, Table 6).", callback=_positive)] = None,
) -> None:
    """Allocate an instance in-process and print the plan."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.planner import PlanOptions, plan_instance

    inst = load_instance(instance)
    opts = PlanOptions(paper_only=paper_only, population=population, generations=generations)
    result, alloc, problem = plan_instance(inst, method.value, seed, opts)
    if plot is not None:
        from tendernet.agent import plots

        plots.save_route_map(plot, problem, alloc.routes, f"{inst.name}: {result.method}, seed {seed}")
    if as_json:
        sys.stdout.write(msgspec.json.format(msgspec.json.encode(result), indent=1).decode() + "\n")
        return
    table = Table(title=f"{inst.name} - {result.method}, seed {seed}")
    for col in ("robot", "route", "distance", "time s"):
        table.add_column(col, justify="right" if col in ("distance", "time s") else "left")
    for rid, route in result.routes.items():
        table.add_row(rid, " ".join(route) or "-", f"{result.per_robot_distance[rid]:.3f}",
                      f"{result.per_robot_time_s[rid]:.1f}")
    out.print(table)
    out.print(f"total distance {result.total_distance:.3f}   makespan {result.makespan:.3f}   "
              f"({result.makespan_s:.1f} s)   wall {result.wall_s:.2f} s")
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
    seeds: Annotated[int | None, typer.Option(help="Seeds to average over (fig7, fig10).", callback=_positive)] = None,
    populations: Annotated[str | None, typer.Option(help="fig7: comma-separated population sizes.")] = None,
) -> None:
    """Reproduce one of the paper's section 4.2 experiments (PNGs + JSON)."""
    from tendernet.agent import experiments

    kwargs: dict = {}
    if seeds is not None and name.value in ("fig7", "fig10"):
        kwargs["seeds"] = seeds
    if populations is not None:
        if name.value != "fig7":
            raise typer.BadParameter("only fig7 takes --populations", param_hint="--populations")
        try:
            pops = [int(p) for p in populations.split(",") if p.strip()]
        except ValueError:
            raise typer.BadParameter(f"not a list of integers: {populations!r}",
                                     param_hint="--populations") from None
        if not pops or min(pops) < 2:
            raise typer.BadParameter("population sizes must be >= 2", param_hint="--populations")
        kwargs["populations"] = pops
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
) -> None:
    """Total distance, makespan and wall time of every method; the gap to OR-Tools if installed."""
    from tendernet.agent.bench import ortools_ref
    from tendernet.agent.bench.run import METRICS, SIZES, VARIANTS, rows_as_dicts, run_bench
    from tendernet.agent.experiments import progress_bar

    size_list = SIZES
    if sizes:
        try:
            size_list = [tuple(int(v) for v in s.lower().split("x")) for s in sizes.split(",")]
            if any(len(s) != 2 or min(s) < 1 for s in size_list):
                raise ValueError
        except ValueError:
            raise typer.BadParameter(f"expected RxT,RxT... e.g. 3x24,10x200; got {sizes!r}",
                                     param_hint="--sizes") from None
    metrics = metric or METRICS
    for mname in metrics:
        if mname not in ("euclidean", "manhattan"):
            raise typer.BadParameter(f"unknown metric {mname!r}", param_hint="--metric")
    if ortools_s <= 0:
        raise typer.BadParameter("must be > 0", param_hint="--ortools-s")
    if not no_ortools and not ortools_ref.available():
        err.print("OR-Tools not installed (pip install -e '.[bench]'): no gap column.")
    steps = len(size_list) * len(metrics) * (len(VARIANTS) + 1)
    with progress_bar("bench", steps) as step:
        rows, memory = run_bench(size_list, metrics, seed, ortools_s, full, step, not no_ortools)
    table = Table(title=f"tendernet bench (seed {seed})")
    for col in ("instance", "method", "total", "makespan", "wall s", "gap vs OR-Tools"):
        table.add_column(col, justify="left" if col in ("instance", "method") else "right")
    for r in rows:
        fmt = (lambda v, f: "-" if v is None else f.format(v))  # noqa: E731
        table.add_row(r.instance, r.method, fmt(r.total_distance, "{:.2f}"), fmt(r.makespan, "{:.2f}"),
                      fmt(r.wall_s, "{:.2f}"), r.note or fmt(r.gap_to_ortools, "{:+.2%}"))
    out.print(table)
    gaps = [r.gap_to_ortools for r in rows if r.method == "aga-cnp" and r.gap_to_ortools is not None]
    paper_gaps = [r.gap_to_ortools for r in rows
                  if r.method == "aga-cnp+paper-only" and r.gap_to_ortools is not None]
    if gaps:
        out.print(f"aga-cnp mean gap to OR-Tools: {sum(gaps) / len(gaps):+.2%} over {len(gaps)} instances")
    if paper_gaps:
        mean_gap = sum(paper_gaps) / len(paper_gaps)
        out.print(f"aga-cnp --paper-only mean gap: {mean_gap:+.2%} over {len(paper_gaps)} instances")
    for name, mib in memory.items():
        out.print(f"peak traced memory, aga-cnp on {name}: {mib:.1f} MiB")
    if json_out is not None:
        json_out.write_text(json.dumps({"rows": rows_as_dicts(rows), "memory_mib": memory}, indent=1))


def _probability(value: float) -> float:
    if not 0.0 <= value < 1.0:
        raise typer.BadParameter(f"must be in [0, 1), got {value}")
    return value


@app.command()
def agent(
    fleet: Annotated[str, typer.Option(help="Fleet name (must match the fleet file).")],
    robot: Annotated[str, typer.Option(help="This robot's id in the fleet file.")],
    config: Annotated[Path, typer.Option(help="Fleet file (TOML or JSON).")],
    journal: Annotated[Path | None, typer.Option(help="Where to journal accepted contracts.")] = None,
    drop: Annotated[float, typer.Option(help="Fault injection: drop each outgoing message with this probability.",
                                        callback=_probability)] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the GA and the fault injector.")] = 0,
    max_s: Annotated[float | None, typer.Option("--max-s", help="Stop after this many seconds.")] = None,
) -> None:
    """Run one robot's agent: a Zenoh peer that bids, and tenders the orders it is elected for."""
    import logging
    import signal
    import threading

    from tendernet.agent.runtime.agent import Agent
    from tendernet.protocol.fleet import load_fleet

    cfg = load_fleet(config)
    if cfg.name != fleet:
        raise typer.BadParameter(f"the fleet file is for fleet {cfg.name!r}, not {fleet!r}", param_hint="--fleet")
    cfg.robot(robot)  # a clear error for an unknown robot
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {robot} %(name)s %(levelname)s %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    path = journal if journal is not None else Path(f".tendernet/{cfg.name}/{robot}.journal.json")
    Agent(cfg, robot, journal_path=path, drop=drop, seed=seed).run(stop, max_s)


@app.command()
def negotiate(
    instance: Annotated[str, typer.Argument(help="Instance JSON file or shipped example name.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the plan in the plan JSON format.")] = False,
    drop: Annotated[float, typer.Option(help="Every agent drops each outgoing message with this probability.",
                                        callback=_probability)] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the agents' GAs and fault injectors.")] = 0,
    timeout_s: Annotated[float, typer.Option("--timeout-s", help="Give up on a wave after this long.")] = 120.0,
) -> None:
    """Start one agent process per robot on loopback, negotiate the instance over Zenoh, print the plan."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.negotiate import NegotiationError
    from tendernet.agent.runtime.negotiate import negotiate as run_negotiation

    inst = load_instance(instance)
    try:
        plan = run_negotiation(inst, drop=drop, seed=seed, timeout_s=timeout_s,
                               progress=lambda w, n: err.print(f"wave {w}: {n} jobs allocated"))
    except NegotiationError as exc:
        err.print(f"tendernet: negotiation failed: {exc}", highlight=False, markup=False)
        raise typer.Exit(1) from None
    if as_json:
        sys.stdout.write(msgspec.json.format(msgspec.json.encode(plan), indent=1).decode() + "\n")
        return
    for rid, route in plan.routes.items():
        out.print(f"{rid:10s} {plan.per_robot_distance[rid]:8.3f}  {' '.join(route)}")
    out.print(f"total distance {plan.total_distance:.3f}   makespan {plan.makespan:.3f}   wall {plan.wall_s:.1f} s")


@app.command("bench-fleet")
def bench_fleet_cmd(
    robots: Annotated[int, typer.Option(help="Agent processes.", callback=_positive)] = 10,
    tasks: Annotated[int, typer.Option(help="Tasks in the one order.", callback=_positive)] = 200,
    seed: Annotated[int, typer.Option(help="Seed of the instance and the agents.")] = 1,
    drop: Annotated[float, typer.Option(help="Fault injection in every agent.", callback=_probability)] = 0.0,
) -> None:
    """Measure the runtime: N agent processes allocating T tasks over Zenoh on loopback."""
    from dataclasses import asdict

    from tendernet.agent.bench.fleet import bench_fleet

    with err.status(f"{robots} agents negotiating {tasks} tasks ..."):
        res = bench_fleet(robots, tasks, seed, drop)
    table = Table(title=f"tendernet bench-fleet: {robots} agents x {tasks} tasks (seed {seed}, drop {drop:g})")
    table.add_column("figure")
    table.add_column("value", justify="right")
    for key, value in asdict(res).items():
        table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    out.print(table)


@app.command()
def world(
    fleet_file: Annotated[Path, typer.Option("--config", "--fleet", help="Fleet file with a [twin] section.")],
    layout: Annotated[str | None, typer.Option(help="Layout name or file (default: the fleet file's).")] = None,
    speedup: Annotated[float | None, typer.Option(help="Simulated seconds per wall second.")] = None,
    record: Annotated[Path | None, typer.Option(help="Write trails and events here on exit (for replay).")] = None,
    events: Annotated[Path | None, typer.Option(help="Ground-truth event log (JSON lines).")] = None,
    max_s: Annotated[float | None, typer.Option("--max-s", help="Stop after this many wall seconds.")] = None,
) -> None:
    """Run the pymunk digital twin as its own process: robots' bodies, shelves, arm dwell."""
    import logging
    import signal
    import threading

    from tendernet.sim2d.layout import LayoutError
    from tendernet.sim2d.server import TwinServer, world_for

    cfg = _fleet_file(fleet_file)
    if cfg.twin.listen is None:
        raise typer.BadParameter("the fleet file has no [twin] listen endpoint", param_hint="--config")
    if speedup is not None and not 0 < speedup <= 10_000:
        raise typer.BadParameter("must be in (0, 10000]", param_hint="--speedup")
    try:
        sim = world_for(cfg, layout)
    except LayoutError as exc:
        raise typer.BadParameter(str(exc), param_hint="--layout") from None
    logging.basicConfig(level=logging.INFO, format="%(asctime)s twin %(levelname)s %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    TwinServer(cfg, sim, speedup or cfg.twin.speedup, record, events).run(stop, max_s)


@app.command()
def run(
    instance: Annotated[str, typer.Argument(help="Instance JSON file or shipped example name.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the plan and the simulated times as JSON.")] = False,
    layout: Annotated[str, typer.Option(help="Layout the twin simulates (name or file).")] = "open",
    speedup: Annotated[float, typer.Option(help="Simulated seconds per wall second.")] = 20.0,
    drop: Annotated[float, typer.Option(help="Fault injection in every agent.", callback=_probability)] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the agents.")] = 0,
    keep: Annotated[Path | None, typer.Option(help="Keep logs, the event log and the twin record here.")] = None,
) -> None:
    """Negotiate over Zenoh, execute in the twin (a separate process), print plan and simulated times."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.negotiate import NegotiationError
    from tendernet.agent.runtime.run import run_instance
    from tendernet.sim2d.layout import LayoutError, load_layout

    inst = load_instance(instance)
    try:
        load_layout(layout)
    except LayoutError as exc:
        raise typer.BadParameter(str(exc), param_hint="--layout") from None
    if not 0 < speedup <= 10_000:
        raise typer.BadParameter("must be in (0, 10000]", param_hint="--speedup")
    try:
        if keep is not None:
            keep.mkdir(parents=True, exist_ok=True)
        report = run_instance(inst, layout, speedup, drop, seed, workdir=keep,
                              say=lambda m: err.print(m, highlight=False))
    except NegotiationError as exc:
        err.print(f"tendernet: run failed: {exc}", highlight=False, markup=False)
        raise typer.Exit(1) from None
    data = report.as_dict()
    if as_json:
        sys.stdout.write(json.dumps(data, indent=1) + "\n")
        return
    sim = data["simulated"]
    for rid, route in report.plan.routes.items():
        out.print(f"{rid:10s} planned {report.plan.per_robot_distance[rid]:7.2f} m, drove "
                  f"{sim['driven_m'].get(rid, 0.0):7.2f} m, done at {sim['completion_s'][rid]:7.1f} s"
                  f" (bound {sim['lower_bound_s'].get(rid, 0.0):7.1f} s)  {' '.join(route)}", highlight=False)
    out.print(f"total distance {report.plan.total_distance:.3f} ({report.plan.instance}'s metric), "
              f"driven {sum(sim['driven_m'].values()):.2f} m; all done at {report.overall_s:.1f} s simulated; "
              f"robot contacts {report.contacts}", highlight=False)


@app.command()
def replay(
    record: Annotated[Path, typer.Argument(help="A twin record (world --record, or run --keep DIR/record.json).")],
    out_dir: Annotated[Path, typer.Option("--out", help="Where to write frames, run.gif and gantt.png.")] = Path("out"),
    frames: Annotated[int, typer.Option(help="How many PNG frames.", callback=_positive)] = 8,
) -> None:
    """Render a twin run: layout, robot trails and task points as PNG frames and a GIF, plus a Gantt chart."""
    from tendernet.sim2d.layout import LayoutError
    from tendernet.sim2d.replay import replay as render

    try:
        paths = render(record, out_dir, frames)
    except LayoutError as exc:
        raise typer.BadParameter(str(exc), param_hint="RECORD") from None
    out.print(f"wrote {len(paths)} files to {out_dir}/ ({paths[-2].name}, {paths[-1].name}, frames)")


@app.command("bench-twin")
def bench_twin_cmd(
    robots: Annotated[str, typer.Option(help="Comma-separated fleet sizes.")] = "4,20,50",
    sim_s: Annotated[float, typer.Option("--sim-s", help="Simulated seconds per run.")] = 120.0,
) -> None:
    """Simulated seconds per wall second of the pymunk world for several fleet sizes (one core)."""
    from tendernet.sim2d.bench import bench_twin

    try:
        sizes = [int(v) for v in robots.split(",")]
    except ValueError:
        raise typer.BadParameter(f"not a list of integers: {robots!r}", param_hint="--robots") from None
    if not sizes or min(sizes) < 1 or sim_s <= 0:
        raise typer.BadParameter("fleet sizes must be >= 1 and --sim-s > 0", param_hint="--robots")
    table = Table(title="tendernet bench-twin (paper warehouse, pick-and-drive loop)")
    for col in ("robots", "simulated s", "wall s", "sim s / wall s", "peak MiB", "contacts"):
        table.add_column(col, justify="right")
    for n in sizes:
        r = bench_twin(n, sim_s)
        table.add_row(str(n), f"{r['sim_s']:.0f}", f"{r['wall_s']:.2f}", f"{r['sim_per_wall']:.0f}",
                      f"{r['peak_mib']:.1f}", str(r["contacts"]))
    out.print(table)


def _fleet_file(path: Path):
    from tendernet.protocol.fleet import load_fleet

    return load_fleet(path)


@app.command()
def up(
    fleet_file: Annotated[Path, typer.Argument(help="Fleet file (TOML or JSON), e.g. deploy/fleets/paper-fig10.toml.")],
    orders: Annotated[str | None, typer.Option(help="Also act as order source: submit this instance's tasks.")] = None,
    logs: Annotated[Path | None, typer.Option(help="Log directory (default .tendernet/<fleet>/logs).")] = None,
    drop: Annotated[float, typer.Option(help="Fault injection in every agent.", callback=_probability)] = 0.0,
    seed: Annotated[int, typer.Option(help="Seed of the agents.")] = 0,
    fresh: Annotated[bool, typer.Option(help="Forget the contracts journaled by an earlier run.")] = False,
) -> None:
    """Start one agent process per robot of a fleet file; Ctrl-C stops them all."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.fleetctl import run_up, state_dir

    cfg = _fleet_file(fleet_file)
    inst = load_instance(orders) if orders else None
    logdir = logs or state_dir(cfg.name) / "logs"
    code = run_up(cfg, fleet_file, logdir, lambda m: err.print(m, highlight=False, markup=False), inst, drop, seed,
                  fresh=fresh)
    raise typer.Exit(code)


def _resolve(fleet: str | None, config: Path | None):
    from tendernet.agent.runtime.fleetctl import resolve_fleet

    try:
        return resolve_fleet(fleet, config)
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--fleet / --config") from None


@app.command()
def order(
    instance: Annotated[str, typer.Argument(help="Instance file or shipped name whose tasks to submit.")],
    fleet: Annotated[str | None, typer.Option(help="A fleet started with `tendernet up` here.")] = None,
    fleet_file: Annotated[Path | None, typer.Option("--config", help="The running fleet's file.")] = None,
    order_id: Annotated[str, typer.Option("--id", help="Order id (one order per wave: ID, ID-w1, ...).")] = "order1",
    wait_s: Annotated[float, typer.Option("--wait-s", help="Wait this long for allocation (0: do not wait).")] = 60.0,
) -> None:
    """Submit orders to a running fleet and wait until they are allocated."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.fleetctl import submit_orders
    from tendernet.agent.runtime.negotiate import NegotiationError

    cfg = _resolve(fleet, fleet_file)
    try:
        held = submit_orders(cfg, load_instance(instance), order_id, wait_s, lambda m: out.print(m))
    except (RuntimeError, NegotiationError) as exc:
        err.print(f"tendernet: error: {exc}", highlight=False, markup=False)
        raise typer.Exit(1) from None
    for job, robots in sorted(held.items()):
        out.print(f"{job:>16s} -> {', '.join(robots)}", highlight=False)


@app.command()
def status(
    fleet: Annotated[str | None, typer.Option(help="Fleet name (one started with `tendernet up` here).")] = None,
    fleet_file: Annotated[Path | None, typer.Option("--config", help="The fleet's file, for its endpoints.")] = None,
) -> None:
    """Live robots, their task lists and credit, and the open tenders."""
    from tendernet.agent.runtime.fleetctl import fleet_status

    cfg = _resolve(fleet, fleet_file)
    contracts, states = fleet_status(cfg)
    table = Table(title=f"fleet {cfg.name}: {len(contracts)} of {len(cfg.robots)} robots live")
    for col in ("robot", "tenders", "credit", "task list"):
        table.add_column(col)
    for r in cfg.robots:
        c = contracts.get(r.id)
        if c is None:
            table.add_row(r.id, "-", "-", "(not live)")
            continue
        credit = " ".join(f"{k}={v:g}" for k, v in sorted(c.credit.items())) or "initial"
        table.add_row(r.id, " ".join(c.tendering) or "-", credit,
                      " ".join(f"{h.order_id}/{h.job.job_id}" for h in c.contracts) or "-")
    out.print(table)
    for st in states:
        out.print(f"order {st.order_id}: tenderer {st.tenderer}, {len(st.assigned)} awarded, "
                  f"{len(st.pool)} in the pool, {len(st.unassignable)} unassignable")


@app.command()
def logs(
    fleet: Annotated[str, typer.Option(help="Fleet name (logs under .tendernet/<fleet>/logs).")],
    logdir: Annotated[Path | None, typer.Option("--dir", help="Log directory, if not the default.")] = None,
    follow: Annotated[bool, typer.Option("--follow", "-f", help="Keep printing new lines.")] = False,
) -> None:
    """Print (and follow) the fleet's log files, each line prefixed by its robot."""
    from tendernet.agent.runtime.fleetctl import follow_logs, state_dir

    try:
        for line in follow_logs(logdir or state_dir(fleet) / "logs", follow):
            out.print(line, highlight=False, markup=False, soft_wrap=True)
    except FileNotFoundError as exc:
        err.print(f"tendernet: error: {exc}", highlight=False, markup=False)
        raise typer.Exit(2) from None
    except KeyboardInterrupt:
        return


def main(argv: list[str] | None = None) -> int:
    """Console entry point: runs the app and turns user mistakes into one-line errors."""
    command = typer.main.get_command(app)
    try:
        result = command.main(args=argv, prog_name="tendernet", standalone_mode=False)
    except _USAGE_ERRORS as exc:
        if type(exc).__name__ == "NoArgsIsHelpError":
            return main([*(argv if argv is not None else sys.argv[1:]), "--help"])
        message = exc.format_message() if hasattr(exc, "format_message") else str(exc)
        message = message.replace("Value error, ", "")
        err.print(f"tendernet: error: {message}", highlight=False, markup=False, soft_wrap=True)
        return 2
    except TendernetError as exc:
        err.print(f"tendernet: error: {exc}", highlight=False, markup=False, soft_wrap=True)
        return 2
    except typer.Abort:
        err.print("tendernet: interrupted", highlight=False, markup=False)
        return 130
    except OSError as exc:  # e.g. an unwritable --out or --plot path
        err.print(f"tendernet: error: {exc.strerror}: {exc.filename}", highlight=False, markup=False, soft_wrap=True)
        return 2
    return result if isinstance(result, int) else 0


def _entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    _entry()
