"""``tendernet bench-fleet``: the runtime measured on loopback, agents as real processes.

One run (:func:`bench_fleet`) submits one order of T tasks to N agent processes and
reports: the time to allocate (every job held by exactly one robot) and to settle (the
improvement step's transfers done, the tenderer says so), each award's latency (round
opened -> award confirmed) and each job's time to settle (first round -> its last
confirmation), from the tenderer's own figures; messages sent per task (every agent's
transport counter); the resident memory of each agent process (sampled from /proc while
it works); and the runtime plan's objective next to the in-process planner's on the same
instance: ``aga-cnp`` as ``tendernet plan`` runs it (one award per round, then the
improvement step, unbounded in time), and the same with the fleet's ``awards_per_round``
(what the runtime's protocol models, :func:`~tendernet.agent.planning.auction.select_awards`).
:func:`sweep` runs it over agents x tasks, skipping (with the reason) what does not fit
the machine in bounded time.
"""

from __future__ import annotations

import re
import tempfile
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import msgspec
import numpy as np

from tendernet.agent.catalog import random_instance
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.agent.planning.auction import AuctionParams
from tendernet.agent.runtime.feeder import FleetClient, jobs_of, plan_from_contracts
from tendernet.agent.runtime.procs import Fleet, fleet_for, free_ports
from tendernet.protocol.fleet import TimingSettings
from tendernet.protocol.instance import Plan

# A 200-task pool priced by 10 GA bidders on a loaded 2-core box needs more than the
# loopback default's half second per round.
BENCH_TIMING = TimingSettings(bid_deadline_s=1.0, confirm_deadline_s=0.5, award_retries=4)
READY_S = 60.0  # 30 peers take 2-3 s to see each other (ZENOH.md); generous on a loaded box
ALLOCATE_S = 600.0

SWEEP_AGENTS = (5, 10, 20, 40)
SWEEP_TASKS = (100, 200, 400, 1000)
# What a sweep runs: agents x tasks up to this (rounds are one per task, and every round
# wakes every agent; 10 x 200 takes ~15 s on the 2-core machine, and time grows about
# with the product), and at most this many agent processes (each ~60 MiB).
SWEEP_MAX_WORK = 8000
SWEEP_MAX_AGENTS = 40
# ... and at most this many tasks: the in-process reference plan (the same instance planned
# by aga-cnp in one process, makespan objective) of 5 x 1000 ran over 7 minutes there
SWEEP_MAX_TASKS = 400

_STATS_ORDER = re.compile(r"STATS order=\S+ awards=(\d+) rounds=(\d+) messages=(\d+) "
                          r"latency_p50=([\d.]+) latency_p99=([\d.]+)")
_STATS_SENT = re.compile(r"STATS transport sent=(\d+) dropped=(\d+)")
_STATS_LAT = re.compile(r"STATS latencies order=\S+ ms=([\d.,]*)")
_STATS_SETTLE = re.compile(r"STATS settle order=\S+ s=([\d.,\-]*)")


def rss_mib(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


@dataclass
class FleetBench:
    robots: int
    tasks: int
    objective: str
    allocate_s: float  # order submitted -> every job held by exactly one robot
    settle_s: float  # ... -> and the tenderer says the plan is settled (transfers done)
    latency_p50_s: float
    latency_p99_s: float
    messages_per_task: float
    rss_mib_mean: float
    rss_mib_max: float
    runtime_value: float  # the runtime plan's objective (makespan in s, or total distance)
    in_process_value: float  # the in-process planner's, same instance and objective
    value_gap: float  # runtime / in-process - 1
    runtime_total: float
    in_process_total: float
    runtime_makespan_s: float
    in_process_makespan_s: float
    rounds: int
    in_process_paper_total: float | None = None
    awards_per_round: int = 1
    # the in-process plan with the runtime's awards per round (None when that is 1: the same plan)
    in_process_k_value: float | None = None
    pricing_budget_s: float | None = None  # the fleet's [timing] setting (None: half the bid deadline)
    latencies_ms: list[float] = field(default_factory=list, repr=False)
    settle_times_s: list[float] = field(default_factory=list, repr=False)

    def figures(self) -> dict[str, object]:
        """The scalar figures (the lists are for the histograms)."""
        return {k: v for k, v in self.__dict__.items() if not isinstance(v, list)}


def _floats(text: str) -> list[float]:
    return [float(x) for x in text.split(",") if x]


def objective_value(plan: Plan, objective: str) -> float:
    return plan.makespan_s if objective == "makespan" else plan.total_distance


def bench_fleet(robots: int = 10, tasks: int = 200, seed: int = 1, drop: float = 0.0,
                keep_logs: Path | None = None, paper: bool = True,
                awards_per_round: int | None = None, in_process: bool = True,
                pricing_budget_s: float | None = None) -> FleetBench:
    """One run; ``awards_per_round``, ``pricing_budget_s``: the fleet's [timing] settings
    (None: their defaults); ``in_process``: also plan in-process for the comparison (NaN when not)."""
    inst = random_instance(robots, tasks, seed)
    objective = inst.objective
    timing = BENCH_TIMING
    if awards_per_round is not None:
        timing = msgspec.structs.replace(timing, awards_per_round=awards_per_round)
    if pricing_budget_s is not None:
        timing = msgspec.structs.replace(timing, pricing_budget_s=pricing_budget_s)
    with tempfile.TemporaryDirectory(prefix="tendernet-bench-") as tmp:
        workdir = Path(tmp)
        config = fleet_for(inst, f"bench{seed}", free_ports(robots), timing)
        fleet = Fleet(config, workdir, drop=drop, seed=seed)
        peak: dict[int, float] = {}
        done = threading.Event()

        def sample() -> None:
            while not done.is_set():
                for proc in list(fleet.procs.values()):
                    peak[proc.pid] = max(peak.get(proc.pid, 0.0), rss_mib(proc.pid))
                done.wait(0.2)

        try:
            fleet.start()
            sampler = threading.Thread(target=sample, daemon=True)
            sampler.start()
            with FleetClient(config, supervisor=fleet) as client:
                client.wait_ready(timeout_s=READY_S)
                order = client.order("bench", jobs_of(inst, 0))
                t0 = time.monotonic()
                client.wait_allocated(order, ALLOCATE_S, settled=False)
                allocate_s = time.monotonic() - t0
                contracts = client.wait_allocated(order, ALLOCATE_S)
                settle_s = time.monotonic() - t0
                plan = plan_from_contracts(inst, contracts, "runtime-aga-cnp", seed, settle_s, order_ids={"bench"})
        finally:
            done.set()
            fleet.stop(timeout_s=10.0)
            if keep_logs is not None:
                keep_logs.mkdir(parents=True, exist_ok=True)
                for log in workdir.glob("*.log"):
                    (keep_logs / log.name).write_bytes(log.read_bytes())
        logs = "\n".join(p.read_text(errors="replace") for p in workdir.glob("*.log"))
    order_stats = _STATS_ORDER.findall(logs)
    sent = sum(int(s) for s, _ in _STATS_SENT.findall(logs))
    p50 = float(order_stats[0][3]) if order_stats else float("nan")
    p99 = float(order_stats[0][4]) if order_stats else float("nan")
    rounds = int(order_stats[0][1]) if order_stats else 0
    lat = _STATS_LAT.findall(logs)
    settle = _STATS_SETTLE.findall(logs)
    k = timing.awards_per_round
    in_k = None
    if in_process:
        in_proc = plan_instance(inst, "aga-cnp", seed, PlanOptions(objective=objective))[0]
        if k > 1:
            in_k = objective_value(plan_instance(inst, "aga-cnp", seed, PlanOptions(
                objective=objective, auction=AuctionParams(awards_per_round=k),
                generations=0 if timing.pricing_budget_s == 0 else None))[0], objective)
    else:
        in_proc = msgspec.structs.replace(plan, makespan_s=float("nan"), total_distance=float("nan"))
    in_paper = plan_instance(inst, "aga-cnp", seed, PlanOptions(paper_only=True, price_top_k=8, objective=objective)
                             )[0].total_distance if paper else None
    rss = np.array(list(peak.values()) or [0.0])
    mine, theirs = objective_value(plan, objective), objective_value(in_proc, objective)
    gap = mine / theirs - 1.0 if theirs else float("nan")
    return FleetBench(robots, tasks, objective, allocate_s, settle_s, p50, p99, sent / max(tasks, 1),
                      float(rss.mean()), float(rss.max()), mine, theirs, gap,
                      plan.total_distance, in_proc.total_distance, plan.makespan_s, in_proc.makespan_s, rounds,
                      in_paper, k, in_k, timing.pricing_budget_s, _floats(lat[0]) if lat else [],
                      _floats(settle[0]) if settle else [])


def text_histogram(values: Iterable[float], bins: int = 12, width: int = 40, unit: str = "") -> list[str]:
    """A horizontal text histogram: one line per bin, ``[lo, hi) count bar``."""
    xs = np.asarray(list(values), dtype=np.float64)
    if xs.size == 0:
        return ["(no values)"]
    hi = float(np.percentile(xs, 99.5)) if xs.size > 20 else float(xs.max())
    edges = np.linspace(float(xs.min()), max(hi, float(xs.min()) + 1e-9), bins + 1)
    counts, _ = np.histogram(np.clip(xs, edges[0], edges[-1]), bins=edges)
    top = max(int(counts.max()), 1)
    lines = []
    for k, n in enumerate(counts):
        more = "+" if k == bins - 1 and hi < xs.max() else " "  # the last bin holds the top 0.5 % too
        label = f"{edges[k]:8.1f} - {f'{edges[k + 1]:.1f}{unit}{more}':<12s}"
        lines.append(f"{label} {int(n):5d} {'#' * round(width * int(n) / top)}")
    return lines


@dataclass
class SweepPoint:
    robots: int
    tasks: int
    result: FleetBench | None = None
    skipped: str = ""  # why it was not run


def sweep_plan(agents: Iterable[int] = SWEEP_AGENTS, tasks: Iterable[int] = SWEEP_TASKS,
               max_work: int = SWEEP_MAX_WORK, max_agents: int = SWEEP_MAX_AGENTS,
               max_tasks: int = SWEEP_MAX_TASKS) -> list[SweepPoint]:
    """The sweep's points, those that do not fit marked skipped with the reason."""
    points = []
    for n in agents:
        for m in tasks:
            why = ""
            if n > max_agents:
                why = f"{n} agent processes > {max_agents} (memory and a 2-core machine)"
            elif m > max_tasks:
                why = (f"{m} tasks > {max_tasks}: the in-process reference plan alone runs over 7 min "
                       f"on the 2-core machine (5 x 1000)")
            elif n * m > max_work:
                why = (f"{n} x {m} = {n * m} agent-rounds > {max_work}: every round wakes every agent, "
                       f"~{n * m / 8000 * 2:.0f}+ min on the 2-core machine")
            points.append(SweepPoint(n, m, skipped=why))
    return points


def sweep(points: list[SweepPoint], seed: int = 1, step: Callable[[SweepPoint], None] = lambda p: None,
          in_process: bool = True) -> list[SweepPoint]:
    """Run every point not skipped (a failed run is recorded as skipped with its error);
    ``in_process``: also plan each instance in-process for the comparison."""
    for p in points:
        if not p.skipped:
            try:
                p.result = bench_fleet(p.robots, p.tasks, seed, paper=False, in_process=in_process)
            except Exception as exc:  # one size failing (a timeout) does not lose the others
                p.skipped = f"failed: {type(exc).__name__}: {exc}"[:300]
        step(p)
    return points
