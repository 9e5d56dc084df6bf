"""Fleet commands: ``agent``, ``negotiate``, ``up``, ``order``, ``status``, ``logs``, ``bench-fleet``."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from tendernet.agent.cli.app import (
    As,
    Drop,
    FleetFile,
    FleetName,
    Objective,
    Seed,
    app,
    err,
    fail,
    fault_spec,
    fleet_config,
    fleet_name,
    out,
    positive,
    speedup_range,
)
from tendernet.agent.cli.planning import plan_summary, print_plan_json


@app.command()
def agent(
    robot: Annotated[str, typer.Option(help="This robot's id in the fleet file.")],
    fleet: FleetName = None,
    config: FleetFile = None,
    journal: Annotated[Path | None, typer.Option(help="Where to journal accepted contracts.")] = None,
    drop: Drop = 0.0,
    seed: Seed = 0,
    max_s: Annotated[float | None, typer.Option("--max-s", help="Stop after this many seconds.")] = None,
    faults: Annotated[str, typer.Option(
        envvar="TENDERNET_FAULTS", callback=fault_spec,
        help="Message faults on what this agent sends, e.g. 'delay=0.05~0.02@award; dup=0.2; reorder=0.3@bid' "
             "(see tendernet.protocol.faults).")] = "",
) -> None:
    """Run one robot's agent: a Zenoh peer that bids, and tenders the orders it is elected for."""
    from tendernet.agent.runtime.entry import run_agent  # also what `python -m tendernet.agent agent` runs

    run_agent(robot, fleet_config(fleet, config), journal, drop, seed, max_s, faults)


@app.command()
def negotiate(
    instance: Annotated[str, typer.Argument(help="Instance JSON file or shipped example name.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the plan in the plan JSON format.")] = False,
    drop: Drop = 0.0,
    seed: Seed = 0,
    timeout_s: Annotated[float, typer.Option("--timeout-s", help="Give up on a wave after this long.")] = 120.0,
    objective: Objective = None,
) -> None:
    """Start one agent process per robot on loopback, negotiate the instance over Zenoh, print the plan."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.negotiate import NegotiationError
    from tendernet.agent.runtime.negotiate import negotiate as run_negotiation

    inst = load_instance(instance)  # every id checked against the wire's before a process starts
    try:
        plan = run_negotiation(inst, drop=drop, seed=seed, timeout_s=timeout_s,
                               progress=lambda w, n: err.print(f"wave {w}: {n} jobs allocated"),
                               objective=None if objective is None else objective.value)
    except NegotiationError as exc:
        fail(f"negotiation: {exc}")
    if as_json:
        print_plan_json(plan)
        return
    for rid, route in plan.routes.items():
        out.print(f"{rid:10s} {plan.per_robot_distance[rid]:8.3f}  {' '.join(route)}")
    out.print(plan_summary(plan))


@app.command("bench-fleet")
def bench_fleet_cmd(
    robots: Annotated[int, typer.Option(help="Agent processes.", callback=positive)] = 10,
    tasks: Annotated[int, typer.Option(help="Tasks in the one order.", callback=positive)] = 200,
    seed: Annotated[int, typer.Option(help="Seed of the instance and the agents.")] = 1,
    drop: Drop = 0.0,
    sweep: Annotated[bool, typer.Option(
        "--sweep", help="Agents 5/10/20/40 x tasks 100/200/400/1000, what fits the machine (the rest skipped, "
                        "said why).")] = False,
    max_work: Annotated[int, typer.Option("--max-work", help="Sweep: skip agents x tasks above this.",
                                          callback=positive)] = 8000,
    max_tasks: Annotated[int, typer.Option("--max-tasks", help="Sweep: skip more tasks than this.",
                                           callback=positive)] = 400,
    json_out: Annotated[Path | None, typer.Option("--json", help="Write the figures as JSON here.")] = None,
    plot: Annotated[Path | None, typer.Option(
        "--plot", help="Write a PNG here: the histograms (one run) or time and memory against tasks and agents "
                       "(sweep).")] = None,
    awards_per_round: Annotated[int | None, typer.Option(
        "--awards-per-round", help="The fleet's [timing] awards_per_round (default: the fleet file's default; "
                                   "1 = the paper's one award per round).", callback=positive)] = None,
    pricing_budget: Annotated[float | None, typer.Option(
        "--pricing-budget", help="The fleet's [timing] pricing_budget_s: seconds a bidder's GA may re-order per "
                                 "call for bids (default: the fleet file's, 0 = insertion prices).",
        min=0.0)] = None,
    reference: Annotated[bool, typer.Option(
        "--reference/--no-reference", help="Also plan in-process on the same instance for the comparison "
                                           "(minutes beyond 400 tasks; without it the gap is not shown).")] = True,
) -> None:
    """Measure the runtime: N agent processes allocating T tasks over Zenoh on loopback."""
    import json

    from tendernet.agent.bench import fleet as bf

    if sweep:
        _bench_sweep(seed, max_work, max_tasks, json_out, plot, reference)
        return
    with err.status(f"{robots} agents negotiating {tasks} tasks ..."):
        res = bf.bench_fleet(robots, tasks, seed, drop, awards_per_round=awards_per_round,
                             pricing_budget_s=pricing_budget, in_process=reference)
    out.print(_figures_table(f"tendernet bench-fleet: {robots} agents x {tasks} tasks (seed {seed}, drop {drop:g})",
                             res.figures()))
    out.print("award latency (round opened -> award confirmed):", highlight=False)
    for line in bf.text_histogram(res.latencies_ms, unit=" ms"):
        out.print("  " + line, highlight=False, markup=False)
    out.print("time to settle per job (first round -> its last confirmation):", highlight=False)
    for line in bf.text_histogram(res.settle_times_s, unit=" s"):
        out.print("  " + line, highlight=False, markup=False)
    if json_out is not None:
        json_out.write_text(json.dumps({**res.figures(), "latencies_ms": res.latencies_ms,
                                        "settle_times_s": res.settle_times_s}, indent=1))
    if plot is not None:
        from tendernet.agent.bench.plots import histograms_png

        out.print(f"wrote {histograms_png(res, plot)}", highlight=False)


def _figures_table(title: str, figures: dict) -> Table:
    table = Table(title=title)
    table.add_column("figure")
    table.add_column("value", justify="right")
    for key, value in figures.items():
        table.add_row(key, f"{value:.4g}" if isinstance(value, float) else str(value))
    return table


def _bench_sweep(seed: int, max_work: int, max_tasks: int, json_out: Path | None, plot: Path | None,
                 reference: bool = True) -> None:
    import json

    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    from tendernet.agent.bench import fleet as bf

    points = bf.sweep_plan(max_work=max_work, max_tasks=max_tasks)
    for p in points:
        if p.skipped:
            err.print(f"skipping {p.robots} agents x {p.tasks} tasks: {p.skipped}", highlight=False)
    with Progress(TextColumn("{task.description}"), BarColumn(), TextColumn("{task.completed}/{task.total}"),
                  TimeElapsedColumn(), console=err) as progress:
        bar = progress.add_task("bench-fleet sweep", total=len(points))

        def step(p: bf.SweepPoint) -> None:
            what = "skipped" if p.skipped else f"settled in {p.result.settle_s:.1f} s" if p.result else "?"
            progress.update(bar, advance=1, description=f"{p.robots} x {p.tasks}: {what}")

        bf.sweep(points, seed, step, in_process=reference)
    objectives = sorted({p.result.objective for p in points if p.result is not None}) or ["-"]
    table = Table(title=f"tendernet bench-fleet --sweep (seed {seed}; objective {', '.join(objectives)}: the "
                        f"runtime plan's against the in-process plan's on the same instance)")
    cols = ("agents", "tasks", "alloc s", "settle s", "p50 ms", "p99 ms", "msg/task", "MiB/agent", "runtime",
            "in-proc", "gap")
    for c in cols:
        table.add_column(c, justify="right", no_wrap=True)
    for p in points:
        r = p.result
        if r is None:  # the reason was printed when the sweep began
            table.add_row(str(p.robots), str(p.tasks), "[red]failed[/]" if p.skipped.startswith("failed")
                          else "[dim]skipped[/]", *[""] * (len(cols) - 3))
            continue
        table.add_row(str(p.robots), str(p.tasks), f"{r.allocate_s:.1f}", f"{r.settle_s:.1f}",
                      f"{1000 * r.latency_p50_s:.0f}", f"{1000 * r.latency_p99_s:.0f}", f"{r.messages_per_task:.1f}",
                      f"{r.rss_mib_mean:.0f}", f"{r.runtime_value:.2f}",
                      "-" if r.in_process_value != r.in_process_value else f"{r.in_process_value:.2f}",  # NaN:
                      "-" if r.value_gap != r.value_gap else f"{r.value_gap:+.1%}")  # no reference
    out.print(table)
    for p in points:
        if p.skipped.startswith("failed"):
            err.print(f"{p.robots} agents x {p.tasks} tasks {escape(p.skipped)}", highlight=False)
    if json_out is not None:
        json_out.write_text(json.dumps([{"robots": p.robots, "tasks": p.tasks, "skipped": p.skipped,
                                         **(p.result.figures() if p.result else {})} for p in points], indent=1))
    if plot is not None:
        from tendernet.agent.bench.plots import sweep_png

        out.print(f"wrote {sweep_png(points, plot)}", highlight=False)


@app.command()
def up(
    fleet_file: Annotated[Path, typer.Argument(help="Fleet file (TOML or JSON), e.g. deploy/fleets/paper-fig10.toml.")],
    orders: Annotated[str | None, typer.Option(help="Also act as order source: submit this instance's tasks.")] = None,
    logs: Annotated[Path | None, typer.Option(help="Log directory (default .tendernet/<fleet>/logs).")] = None,
    drop: Drop = 0.0,
    seed: Seed = 0,
    fresh: Annotated[bool, typer.Option(help="Forget the contracts journaled by an earlier run.")] = False,
    as_: As = None,
    twin: Annotated[bool, typer.Option("--twin", help="Also start the digital twin; robots execute in it.")] = False,
    layout: Annotated[str | None, typer.Option(help="The twin's layout (name or file; default: the fleet file's).")]
    = None,
    speedup: Annotated[float | None, typer.Option(help="The twin's simulated seconds per wall second.",
                                                  callback=speedup_range)] = None,
) -> None:
    """Start one agent process per robot of a fleet file (and the twin, with --twin); Ctrl-C stops them all."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.fleetctl import run_up, state_dir, with_twin
    from tendernet.protocol.fleet import load_fleet
    from tendernet.sim2d.layout import load_layout

    cfg = load_fleet(fleet_file)
    if (layout is not None or speedup is not None) and not twin:
        raise typer.BadParameter("--layout and --speedup are the twin's: add --twin", param_hint="--layout")
    config_path: Path | None = fleet_file
    if twin:
        cfg = with_twin(cfg, layout, speedup)
        load_layout(cfg.twin.layout)  # a bad layout is one line now, not a dead twin later
        config_path = None  # the agents read the fleet file with the twin's endpoint (written to the log dir)
    inst = load_instance(orders) if orders else None
    logdir = logs or state_dir(cfg.name) / "logs"
    code = run_up(cfg, config_path, logdir, lambda m: err.print(m, highlight=False, markup=False), inst, drop,
                  seed, fresh=fresh, identity=as_, twin=twin)
    raise typer.Exit(code)


@app.command()
def order(
    instance: Annotated[str, typer.Argument(
        help="Instance file or shipped name whose tasks to submit, or an order file (ORDERS.jsonl) to feed.")],
    fleet: FleetName = None,
    config: FleetFile = None,
    order_id: Annotated[str, typer.Option("--id", help="Order id (one order per wave: ID, ID-w1, ...).")] = "order1",
    wait_s: Annotated[float, typer.Option("--wait-s", help="Wait this long for allocation (0: do not wait).")] = 60.0,
    as_: As = None,
) -> None:
    """Submit orders to a running fleet and wait until they are allocated.

    Given an order file (ORDERS.jsonl, docs/order-format.md), feed its customer orders at
    their arrival times (on the twin's clock with `up --twin`) as pick-by-order jobs.
    """
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.fleetctl import feed_orders, submit_orders
    from tendernet.agent.runtime.negotiate import NegotiationError

    cfg = fleet_config(fleet, config)
    if instance.endswith(".jsonl"):
        from tendernet.agent.warehouse.catalogue import load_catalogue
        from tendernet.protocol.orders import read_orders

        orders = read_orders(Path(instance), {s.id for s in load_catalogue().skus})
        try:
            n = feed_orders(cfg, orders, lambda m: out.print(m, highlight=False, markup=False), identity=as_)
        except RuntimeError as exc:
            fail(str(exc))
        out.print(f"{n} orders fed; follow them with `tendernet top --fleet {cfg.name}`", highlight=False)
        return
    try:
        held = submit_orders(cfg, load_instance(instance), order_id, wait_s, lambda m: out.print(m), identity=as_)
    except (RuntimeError, NegotiationError) as exc:
        fail(str(exc))
    for job, robots in sorted(held.items()):
        out.print(f"{job:>16s} -> {', '.join(robots)}", highlight=False)


def status_table(cfg, contracts) -> Table:
    table = Table(title=f"fleet {cfg.name}: {len(contracts)} of {len(cfg.robots)} robots live")
    for col in ("robot", "tenders", "credit", "bad in", "refused", "faults", "task list"):
        table.add_column(col)
    for r in cfg.robots:
        c = contracts.get(r.id)
        if c is None:
            table.add_row(r.id, "-", "-", "-", "-", "-", "(not live)")
            continue
        credit = " ".join(f"{k}={v:g}" for k, v in sorted(c.credit.items())) or "initial"
        held = " ".join(f"{h.order_id}/{h.job.job_id}" for h in c.contracts) or "-"
        if c.isolated:  # it reaches none of its configured peers: say it where the operator looks
            held = f"[bold red]ISOLATED: reaches no peer[/] {held}"
        if c.journal:
            held = f"[bold red]JOURNAL{' (recovering)' if c.recovering else ''}: {escape(c.journal)}[/] {held}"
        bad = _counts(c.bad_in) + (f"; queue full: {c.queue_dropped} dropped" if c.queue_dropped else "")
        # failures of the robot's own loop (a guarded step raised: a bug, counted; its log has the traceback)
        faults = " ".join(f"{k}={n}" for k, n in sorted(c.faults.items())) or "0"
        table.add_row(r.id, " ".join(c.tendering) or "-", credit, bad, _counts(c.refused), faults, held)
    return table


def _counts(per_key: dict[str, int]) -> str:
    """Bad or refused messages: the total, and the key with most (it names its sender)."""
    if not per_key:
        return "0"
    key, n = max(per_key.items(), key=lambda kv: kv[1])
    return f"{sum(per_key.values())} (most: {n} on {key})"


@app.command()
def status(fleet: FleetName = None, config: FleetFile = None, as_: As = None) -> None:
    """Live robots, their task lists and credit, and the open tenders."""
    from tendernet.agent.runtime.fleetctl import fleet_status

    cfg = fleet_config(fleet, config)
    contracts, states = fleet_status(cfg, identity=as_)
    out.print(status_table(cfg, contracts))
    for st in states:
        out.print(f"order {st.order_id}: tenderer {st.tenderer}, {len(st.assigned)} awarded, "
                  f"{len(st.pool)} in the pool, {len(st.unassignable)} unassignable")


@app.command()
def logs(
    fleet: Annotated[str, typer.Option("--fleet", envvar="TENDERNET_FLEET",
                                       help="Fleet name (logs under .tendernet/<fleet>/logs).",
                                       callback=fleet_name)],
    logdir: Annotated[Path | None, typer.Option("--dir", help="Log directory, if not the default.")] = None,
    follow: Annotated[bool, typer.Option("--follow", "-f", help="Keep printing new lines.")] = False,
) -> None:
    """Print (and follow) the fleet's log files, each line prefixed by its robot."""
    from tendernet.agent.runtime.fleetctl import follow_logs, state_dir

    try:
        for line in follow_logs(logdir or state_dir(fleet) / "logs", follow):
            out.print(line, highlight=False, markup=False, soft_wrap=True)
    except FileNotFoundError as exc:
        fail(str(exc), code=2)
    except KeyboardInterrupt:
        return
