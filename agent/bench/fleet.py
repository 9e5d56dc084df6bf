"""``tendernet bench-fleet``: the runtime measured on loopback, agents as real processes.

Reports the time to allocate one order of T tasks among N agent processes, the per-award
latency (round opened -> award confirmed, p50 / p99, from the tenderer's own figures),
messages sent per task (every agent's transport counter), the resident memory of each
agent process (sampled from /proc while it works), and the plan's total distance next
to the in-process planner's on the same instance.
"""

from __future__ import annotations

import re
import tempfile
import threading
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tendernet.agent.catalog import random_instance
from tendernet.agent.planner import PlanOptions, plan_instance
from tendernet.agent.runtime.feeder import FleetClient, jobs_of, plan_from_contracts
from tendernet.agent.runtime.procs import Fleet, fleet_for, free_ports
from tendernet.protocol.fleet import TimingSettings

# A 200-task pool priced by 10 GA bidders on a loaded 2-core box needs more than the
# loopback default's half second per round.
BENCH_TIMING = TimingSettings(bid_deadline_s=1.0, confirm_deadline_s=0.5, award_retries=4)
READY_S = 60.0  # 30 peers take 2-3 s to see each other (ZENOH.md); generous on a loaded box
ALLOCATE_S = 180.0

_STATS_ORDER = re.compile(r"STATS order=\S+ awards=(\d+) rounds=(\d+) messages=(\d+) "
                          r"latency_p50=([\d.]+) latency_p99=([\d.]+)")
_STATS_SENT = re.compile(r"STATS transport sent=(\d+) dropped=(\d+)")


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
    allocate_s: float
    latency_p50_s: float
    latency_p99_s: float
    messages_per_task: float
    rss_mib_mean: float
    rss_mib_max: float
    runtime_total: float
    in_process_total: float
    in_process_paper_total: float
    rounds: int


def bench_fleet(robots: int = 10, tasks: int = 200, seed: int = 1, drop: float = 0.0,
                keep_logs: Path | None = None) -> FleetBench:
    inst = random_instance(robots, tasks, seed)
    with tempfile.TemporaryDirectory(prefix="tendernet-bench-") as tmp:
        workdir = Path(tmp)
        config = fleet_for(inst, f"bench{seed}", free_ports(robots), BENCH_TIMING)
        fleet = Fleet(config, workdir, drop=drop, seed=seed)
        peak: dict[int, float] = {}
        done = threading.Event()

        def sample() -> None:
            while not done.is_set():
                for proc in fleet.procs.values():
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
                contracts = client.wait_allocated(order, ALLOCATE_S)
                allocate_s = time.monotonic() - t0
                plan = plan_from_contracts(inst, contracts, "runtime-aga-cnp", seed, allocate_s, order_ids={"bench"})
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
    in_proc = plan_instance(inst, "aga-cnp", seed)[0].total_distance
    in_paper = plan_instance(inst, "aga-cnp", seed, PlanOptions(paper_only=True, price_top_k=8))[0].total_distance
    rss = np.array(list(peak.values()) or [0.0])
    return FleetBench(robots, tasks, allocate_s, p50, p99, sent / max(tasks, 1), float(rss.mean()), float(rss.max()),
                      plan.total_distance, in_proc, in_paper, rounds)
