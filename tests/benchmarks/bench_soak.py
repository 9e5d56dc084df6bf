"""Soak: a fleet executing a steady stream of orders in the twin; is each agent's memory flat? (issue 8)

    python tests/benchmarks/bench_soak.py [--robots 4] [--seconds 180] [--every 0.5] [--speedup 60]

Starts the twin and one agent per robot (real processes on loopback), then submits a
small order (3 jobs at seeded random points of a 30 m x 30 m plane) every ``--every``
wall seconds for ``--seconds``, while the robots execute them in the twin at
``--speedup`` (the default, 180 s at 60x, is three simulated hours of work).  Every 10 s
it samples each agent's resident memory (/proc/<pid>/status, VmRSS).  Finished orders
are forgotten after the agents' retention period (agent/runtime/agent.py,
FINISHED_RETENTION_S = 60 s), so after the first minute the resident memory should stop
growing with the number of orders: it prints the samples, the growth from the first
sample after warm-up to the last, and that growth per 100 orders.  At the end it checks
in the twin's ground-truth event log that every submitted job was driven to.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from tendernet.agent.runtime.feeder import ORDER_RESEND_S, FleetClient
from tendernet.agent.runtime.procs import Fleet
from tendernet.agent.runtime.run import run_fleet_config
from tendernet.protocol.instance import Instance, Robot
from tendernet.protocol.messages import JobSpec
from tendernet.protocol.twinlog import read_events

SAMPLE_EVERY_S = 10.0
DRAIN_S = 300.0  # at most this long for the robots to finish what they hold after the last order
WARMUP_S = 30.0


def rss_mib(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return float("nan")


def resend(client: FleetClient, pending: dict, every_s: float = ORDER_RESEND_S) -> None:
    """Submit again what no tenderer has taken yet (the feeder's duty: an order may be lost on the way)."""
    client.pump()
    now = time.monotonic()
    for oid, (order, sent) in list(pending.items()):
        if oid in client.states:
            del pending[oid]
        elif now - sent >= every_s:
            client.submit(order)
            pending[oid] = (order, now)


def main(robots: int = 4, seconds: float = 180.0, every: float = 0.5, speedup: float = 60.0,
         seed: int = 0, out=print, keep: Path | None = None) -> dict[str, float]:
    rng = np.random.default_rng(seed)
    inst = Instance(name="soak", robots=[Robot(id=f"R{k + 1}", start=(1.0 + 2 * k, 1.0), speed=1.5)
                                         for k in range(robots)], tasks=[])
    with tempfile.TemporaryDirectory(prefix="tendernet-soak-") as tmp:
        work = Path(keep) if keep is not None else Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        config = run_fleet_config(inst, "open", speedup, "soak")
        fleet = Fleet(config, work)
        fleet.start_twin(work / "events.jsonl", work / "record.json")
        fleet.start()
        submitted: list[str] = []
        pending: dict = {}  # order id -> (order, last sent): not yet taken by a tenderer
        samples: list[tuple[float, int, list[float]]] = []
        # a job counts once seen done: every peer forgets an order a minute after it is done
        # (FINISHED_RETENTION_S), so the robots are asked at every sample, not only at the end
        done: set[str] = set()
        try:
            with FleetClient(config, supervisor=fleet) as client:
                client.wait_ready(twin=True, timeout_s=60.0)
                pids = {r: p.pid for r, p in fleet.agents().items()}
                t0 = next_sample = time.monotonic()
                n = 0
                limit = int(seconds / every) + 1  # bounded in count and in time
                while n < limit and (now := time.monotonic()) - t0 < seconds:
                    jobs = [JobSpec(job_id=f"o{n}j{k}", at=tuple(float(v) for v in rng.uniform(0, 30, 2)),
                                    service_s=2.0) for k in range(3)]
                    pending[f"o{n}"] = (client.order(f"o{n}", jobs), time.monotonic())
                    client.submit(pending[f"o{n}"][0])
                    submitted += [j.job_id for j in jobs]
                    n += 1
                    if now >= next_sample:
                        next_sample += SAMPLE_EVERY_S
                        samples.append((now - t0, n, [rss_mib(p) for p in pids.values()]))
                        for c in client.contracts().values():
                            done |= {h.job.job_id for h in c.contracts if h.done}
                        out(f"t={now - t0:6.1f} s  orders={n:5d}  RSS MiB per agent: "
                            + " ".join(f"{v:6.1f}" for v in samples[-1][2]))
                    while (left := t0 + n * every - time.monotonic()) > 0:  # pace: one order per `every`
                        client.pump(min(left, 0.1))
                        time.sleep(max(0.0, min(left, 0.1) - 0.001))
                    resend(client, pending)
                samples.append((time.monotonic() - t0, n, [rss_mib(p) for p in pids.values()]))
                # let every order finish: the robots work off what they hold
                until = time.monotonic() + DRAIN_S
                while len(done) < len(submitted) and time.monotonic() < until:
                    resend(client, pending)
                    for c in client.contracts().values():
                        done |= {h.job.job_id for h in c.contracts if h.done}
                    client.pump(0.5)
                drained_s = time.monotonic() - t0 - seconds
        finally:
            fleet.stop()
        arrived = {e.job_id for e in read_events(work / "events.jsonl") if e.kind == "arrived"}
    warm = next((s for s in samples if s[0] >= WARMUP_S), samples[0])
    end = samples[-1]
    growth = [b - a for a, b in zip(warm[2], end[2], strict=True)]
    orders = max(end[1] - warm[1], 1)
    figures = {
        "orders": float(end[1]),
        "simulated_h": (end[0] * speedup) / 3600.0,
        "rss_warm_mib_mean": float(np.mean(warm[2])),
        "rss_end_mib_mean": float(np.mean(end[2])),
        "growth_mib_max": float(max(growth)),
        "growth_mib_per_100_orders_max": float(max(growth)) * 100.0 / orders,
        "jobs_submitted": float(len(submitted)),
        "jobs_not_driven_to": float(len(set(submitted) - arrived)),
        "drain_s": drained_s,
    }
    out(f"{end[1]} orders ({len(submitted)} jobs) over {end[0]:.0f} s wall = {figures['simulated_h']:.1f} simulated h; "
        f"RSS per agent {figures['rss_warm_mib_mean']:.1f} MiB at {warm[0]:.0f} s -> "
        f"{figures['rss_end_mib_mean']:.1f} MiB at the end; worst growth {figures['growth_mib_max']:+.1f} MiB "
        f"({figures['growth_mib_per_100_orders_max']:+.2f} MiB per 100 orders); "
        f"jobs never driven to: {int(figures['jobs_not_driven_to'])}; the last job done {drained_s:.0f} s after "
        "the last order")
    return figures


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=4)
    ap.add_argument("--seconds", type=float, default=180.0)
    ap.add_argument("--every", type=float, default=0.5)
    ap.add_argument("--speedup", type=float, default=60.0)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--keep", type=Path, default=None, help="keep the logs, journals and twin log here")
    a = ap.parse_args()
    main(a.robots, a.seconds, a.every, a.speedup, a.seed, keep=a.keep)
