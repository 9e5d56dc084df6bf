"""Digital-twin commands: ``world``, ``run``, ``replay``, ``bench-twin``."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from tendernet.agent.cli.app import (
    Drop,
    FleetFile,
    FleetName,
    Objective,
    Seed,
    app,
    fail,
    fleet_config,
    out,
    positive,
    speedup_range,
)


def _layout(name: str) -> None:
    """Check a layout name or file now, as a one-line error naming ``--layout``."""
    from tendernet.sim2d.layout import LayoutError, load_layout

    try:
        load_layout(name)
    except LayoutError as exc:
        raise typer.BadParameter(str(exc), param_hint="--layout") from None


@app.command()
def world(
    fleet: FleetName = None,
    config: FleetFile = None,
    layout: Annotated[str | None, typer.Option(help="Layout name or file (default: the fleet file's).")] = None,
    speedup: Annotated[float | None, typer.Option(help="Simulated seconds per wall second.",
                                                  callback=speedup_range)] = None,
    record: Annotated[Path | None, typer.Option(help="Write trails and events here on exit (for replay).")] = None,
    events: Annotated[Path | None, typer.Option(help="Ground-truth event log (JSON lines).")] = None,
    max_s: Annotated[float | None, typer.Option("--max-s", help="Stop after this many wall seconds.")] = None,
) -> None:
    """Run the pymunk digital twin as its own process: robots' bodies, shelves, arm dwell."""
    import logging
    import signal
    import threading

    from tendernet.sim2d.server import TwinServer, world_for

    cfg = fleet_config(fleet, config)
    if cfg.twin.listen is None:
        raise typer.BadParameter("the fleet file has no [twin] listen endpoint", param_hint="--config")
    if layout is not None:
        _layout(layout)
    sim = world_for(cfg, layout)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s twin %(levelname)s %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    TwinServer(cfg, sim, speedup or cfg.twin.speedup, record, events).run(stop, max_s)


def run_lines(report, data: dict) -> list[str]:
    sim = data["simulated"]
    lines = [f"{rid:10s} planned {report.plan.per_robot_distance[rid]:7.2f} m, drove "
             f"{sim['driven_m'].get(rid, 0.0):7.2f} m, done at {sim['completion_s'][rid]:7.1f} s"
             f" (bound {sim['lower_bound_s'].get(rid, 0.0):7.1f} s)  {' '.join(route)}"
             for rid, route in report.plan.routes.items()]
    lines.append(f"total distance {report.plan.total_distance:.3f} ({report.plan.instance}'s metric), "
                 f"driven {sum(sim['driven_m'].values()):.2f} m; all done at {report.overall_s:.1f} s simulated; "
                 f"robot contacts {report.contacts}")
    from tendernet.agent.cli.planning import plan_summary

    lines.append(f"plan: {plan_summary(report.plan)}")
    return lines


@app.command()
def run(
    instance: Annotated[str, typer.Argument(help="Instance JSON file or shipped example name.")],
    as_json: Annotated[bool, typer.Option("--json", help="Print the plan and the simulated times as JSON.")] = False,
    layout: Annotated[str | None, typer.Option(
        help="Layout the twin simulates (name or file; default: the instance's, else the open plane).")] = None,
    speedup: Annotated[float, typer.Option(help="Simulated seconds per wall second.", callback=speedup_range)] = 20.0,
    drop: Drop = 0.0,
    seed: Seed = 0,
    keep: Annotated[Path | None, typer.Option(help="Keep logs, the event log and the twin record here.")] = None,
    objective: Objective = None,
    config: FleetFile = None,
) -> None:
    """Negotiate over Zenoh, execute in the twin (a separate process), print plan and simulated times.

    Given an order file (ORDERS.jsonl) and a fleet file (--config), run a warehouse shift
    instead: every order fed on the twin's clock, to the last delivery, then a report.
    """
    from tendernet.agent.cli.shift import is_order_file, run_orders

    if is_order_file(instance):
        run_orders(Path(instance), config, layout, speedup, keep, as_json)
        return
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.negotiate import NegotiationError
    from tendernet.agent.runtime.run import run_instance

    inst = load_instance(instance)
    layout = layout or inst.layout or "open"  # an instance that names its scene is driven in it
    _layout(layout)
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
    try:
        report = run_instance(inst, layout, speedup, drop, seed, workdir=keep,
                              say=lambda m: out.print(m, highlight=False) if not as_json else None,
                              objective=None if objective is None else objective.value)
    except NegotiationError as exc:
        fail(f"run: {exc}")
    data = report.as_dict()
    if as_json:
        sys.stdout.write(json.dumps(data, indent=1) + "\n")
        return
    for line in run_lines(report, data):
        out.print(line, highlight=False)


@app.command()
def replay(
    record: Annotated[Path, typer.Argument(help="A twin record (world --record, or run --keep DIR/record.json).")],
    out_dir: Annotated[Path, typer.Option("--out", help="Where to write frames, run.gif and gantt.png.")] = Path("out"),
    frames: Annotated[int, typer.Option(help="How many PNG frames.", callback=positive)] = 8,
) -> None:
    """Render a twin run: layout, robot trails and task points as PNG frames and a GIF, plus a Gantt chart."""
    from tendernet.sim2d.replay import replay as render

    paths = render(record, out_dir, frames)
    out.print(f"wrote {len(paths)} files to {out_dir}/ ({paths[-2].name}, {paths[-1].name}, frames)")


def _sizes(value: str, hint: str, allow_none: bool = False) -> list[int]:
    if allow_none and value.strip().lower() in ("", "none", "0"):
        return []
    try:
        sizes = [int(v) for v in value.split(",")]
    except ValueError:
        raise typer.BadParameter(f"not a list of integers: {value!r}", param_hint=hint) from None
    if not sizes or min(sizes) < 1:
        raise typer.BadParameter("fleet sizes must be >= 1", param_hint=hint)
    return sizes


def _whole_run(robots: int, seed: int = 0) -> dict:
    """``tendernet run`` (twin and one agent per robot, separate processes) on a generated warehouse
    instance of three aisle picks per robot, the twin's clock as fast as it goes: its simulated
    seconds per wall second, start-up included."""
    import tempfile
    import time

    import numpy as np

    from tendernet.agent.runtime.run import run_instance
    from tendernet.protocol.instance import Instance, Robot, Task
    from tendernet.protocol.twinlog import read_record
    from tendernet.sim2d.bench import free_points
    from tendernet.sim2d.layout import load_layout

    layout = load_layout("paper-warehouse")
    rng = np.random.default_rng(seed)
    starts, picks = free_points(layout, rng, robots), free_points(layout, rng, 3 * robots)
    inst = Instance(name=f"bench-run-{robots}", layout="paper-warehouse",
                    robots=[Robot(id=f"R{k:02d}", start=s, speed=1.5, capabilities={"move": 1, "grasp": 1})
                            for k, s in enumerate(starts)],
                    tasks=[Task(id=f"p{k}", at=(round(x, 2), round(y, 2)), kind="pick", requires={"grasp": 1})
                           for k, (x, y) in enumerate(picks)])
    with tempfile.TemporaryDirectory(prefix="tendernet-bench-") as tmp:
        t0 = time.perf_counter()
        report = run_instance(inst, layout="paper-warehouse", speedup=10_000.0, seed=seed, workdir=Path(tmp))
        wall = time.perf_counter() - t0
        record = read_record(Path(tmp) / "record.json")
    return {"robots": robots, "jobs": len(inst.tasks), "wall_s": wall, "sim_s": record.t_end,
            "sim_per_wall": record.t_end / wall, "completion_s": report.overall_s,
            "contacts_per_robot_hour": record.contacts_per_robot_hour}


@app.command("bench-twin")
def bench_twin_cmd(
    robots: Annotated[str, typer.Option(help="Comma-separated fleet sizes for the world alone.")] = "4,20,50",
    sim_s: Annotated[float, typer.Option("--sim-s", help="Simulated seconds per run.")] = 120.0,
    baseline: Annotated[bool, typer.Option(help="Also run every robot's control every physics step (the schedule "
                                                "before vectorising), for a ratio in the same run.")] = True,
    runs: Annotated[str, typer.Option(help="Fleet sizes of whole runs (twin plus agents as processes); "
                                           "'none' to skip.")] = "4,10,20",
) -> None:
    """How fast the pymunk world runs on one core, its memory and contacts; and whole runs (twin plus agents)."""
    from tendernet.sim2d.bench import bench_twin

    sizes = _sizes(robots, "--robots")
    whole = _sizes(runs, "--runs", allow_none=True)
    if sim_s <= 0:
        raise typer.BadParameter(f"must be > 0, got {sim_s:g}", param_hint="--sim-s")
    table = Table(title="tendernet bench-twin: the world alone (paper warehouse, pick-and-drive loop, one core)")
    cols = ["robots", "simulated s", "wall s", "sim s / wall s", "sim s / CPU s"]
    cols += ["every-step control sim s / CPU s", "speed-up"] if baseline else []
    cols += ["peak MiB (world)", "RSS MiB (process)", "contacts", "contacts / robot-hour"]
    for col in cols:
        table.add_column(col, justify="right")
    for n in sizes:
        r = bench_twin(n, sim_s)
        row = [str(n), f"{r['sim_s']:.0f}", f"{r['wall_s']:.2f}", f"{r['sim_per_wall']:.0f}", f"{r['sim_per_cpu']:.0f}"]
        if baseline:
            b = bench_twin(n, sim_s, control_hz=20.0)
            row += [f"{b['sim_per_cpu']:.0f}", f"{r['sim_per_cpu'] / b['sim_per_cpu']:.1f}x"]
        row += [f"{r['peak_mib']:.1f}", f"{r['rss_mib']:.0f}", str(r["contacts"]),
                f"{r['contacts_per_robot_hour']:.1f}"]
        table.add_row(*row)
    out.print(table)
    if not whole:
        return
    table = Table(title="whole runs: tendernet run on a generated warehouse instance (3 picks per robot), "
                        "the twin's clock as fast as it goes")
    for col in ("robots", "jobs", "wall s", "twin simulated s", "sim s / wall s", "completion s (simulated)",
                "contacts / robot-hour"):
        table.add_column(col, justify="right")
    for n in whole:
        r = _whole_run(n)
        table.add_row(str(n), str(r["jobs"]), f"{r['wall_s']:.1f}", f"{r['sim_s']:.0f}", f"{r['sim_per_wall']:.0f}",
                      f"{r['completion_s']:.0f}", f"{r['contacts_per_robot_hour']:.1f}")
    out.print(table)
