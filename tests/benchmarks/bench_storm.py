"""A rogue peer's call-for-bids storm on the default (unauthenticated) configuration: what
it costs each agent, and whether a real order still allocates in time (issue 9).

    python tests/benchmarks/bench_storm.py [--rate 400] [--seconds 10] [--jobs 200]

Four agents of ``paper-fig10`` on loopback.  The rogue is a raw Zenoh session that dials
every robot and, for ``--seconds``, publishes ``--rate`` calls for bids per second, each a
pool of ``--jobs`` invented jobs for an invented order, round-robin over three forms:
as itself with no liveliness token (dropped undecoded: robot-only keys); as a live robot,
on that robot's key (without an ACL anyone may put there; decoded, then refused when that
robot is not the order's tenderer, and rate-limited per sender when it is); and as a
ghost robot with its own token (a member the default configuration cannot tell from a
real one: its calls on invented orders are priced a few times, then answered "busy").
Each agent's CPU is read from /proc (user + system) over the idle baseline and over the
storm; a real order is allocated before the storm and during it, and both times printed.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import threading
import time
from pathlib import Path

from tendernet.agent.catalog import load_instance
from tendernet.agent.runtime.feeder import FleetClient, holders, jobs_of
from tendernet.agent.runtime.procs import Fleet, fleet_for, free_ports
from tendernet.protocol import keys
from tendernet.protocol.bus import Bus, peer_config
from tendernet.protocol.messages import CallForBids, JobSpec, encode

TICKS = os.sysconf("SC_CLK_TCK")


def cpu_s(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / TICKS  # utime + stime


def allocate(client: FleetClient, order_id: str, jobs: list[JobSpec], timeout_s: float = 60.0) -> float:
    t0 = time.monotonic()
    contracts = client.wait_allocated(client.order(order_id, jobs), timeout_s)
    held = holders(contracts, order_id)
    assert sorted(held) == sorted(j.job_id for j in jobs) and all(len(h) == 1 for h in held.values()), held
    return time.monotonic() - t0


def storm(rogue: Bus, fleet_name: str, robots: list[str], rate: float, seconds: float, n_jobs: int,
          forms: tuple[int, ...] = (0, 1, 2)) -> int:
    pool = [JobSpec(job_id=f"x{k}", at=(float(k % 17), float(k % 13))) for k in range(n_jobs)]
    sent, t0 = 0, time.monotonic()
    limit = int(rate * seconds)  # bounded in count and in time
    while sent < limit and time.monotonic() - t0 < seconds + 5.0:
        target = robots[sent % len(robots)]
        form = forms[sent % len(forms)]
        sender = {0: "rogue", 1: robots[(sent + 1) % len(robots)], 2: "ghost"}[form]
        order_id = f"inv{sent}"
        msg = CallForBids(sender=sender, msg_id=f"s{sent}", order_id=order_id, round=1, tenderer=sender, pool=pool)
        rogue.put(keys.inbox(fleet_name, sender, target), encode(msg))
        sent += 1
        ahead = sent / rate - (time.monotonic() - t0)
        if ahead > 0:
            time.sleep(ahead)
    return sent


def main(rate: float = 400.0, seconds: float = 10.0, n_jobs: int = 200, out=print,
         forms: tuple[int, ...] = (0, 1, 2)) -> dict[str, float]:
    inst = load_instance("paper-fig10")
    with tempfile.TemporaryDirectory() as tmp:
        config = fleet_for(inst, "storm", free_ports(len(inst.robots)))
        fleet = Fleet(config, Path(tmp))
        fleet.start()
        try:
            with FleetClient(config, supervisor=fleet) as client, \
                    Bus(peer_config([], [r.listen for r in config.robots], config.zenoh.lease_ms)) as rogue:
                client.wait_ready(timeout_s=60.0)
                robots = [r.id for r in config.robots]
                pids = {r: p.pid for r, p in fleet.agents().items()}
                jobs = jobs_of(inst, 0)
                quiet = allocate(client, "before", jobs)
                c0, w0 = {r: cpu_s(p) for r, p in pids.items()}, time.monotonic()
                time.sleep(seconds)
                idle = {r: (cpu_s(p) - c0[r]) / (time.monotonic() - w0) for r, p in pids.items()}
                rogue.declare_token(keys.alive(config.name, "ghost"))
                time.sleep(1.0)  # the ghost joins the membership
                c0, w0 = {r: cpu_s(p) for r, p in pids.items()}, time.monotonic()
                sent = storm(rogue, config.name, robots, rate, seconds, n_jobs, forms)  # the storm alone
                wall = time.monotonic() - w0
                busy = {r: (cpu_s(p) - c0[r]) / wall for r, p in pids.items()}
                result: dict[str, float] = {}  # then a real order, submitted a moment into a second storm
                real = threading.Thread(target=lambda: result.__setitem__(
                    "t", (time.sleep(min(1.0, seconds / 3)), allocate(client, "during", jobs))[1]))
                real.start()
                storm(rogue, config.name, robots, rate, seconds, n_jobs, forms)
                real.join(timeout=90.0)
                fleet.check()
        finally:
            fleet.stop()
    extra = {r: 100 * (busy[r] - idle[r]) for r in busy}
    out(f"storm: {sent} calls for bids of {n_jobs} jobs in {wall:.1f} s ({sent / wall:.0f}/s), "
        f"a third each: no token, forged on a live robot's key, a ghost robot with a token")
    for r in sorted(busy):
        out(f"  {r}: {100 * idle[r]:.1f} % of a core idle, {100 * busy[r]:.1f} % during the storm "
            f"(+{extra[r]:.1f} points)")
    out(f"real order of {len(jobs)} jobs: allocated in {quiet:.2f} s before the storm, "
        f"{result.get('t', float('nan')):.2f} s during it (ratio {result.get('t', float('nan')) / quiet:.2f})")
    return {"max_extra_pct": max(extra.values()), "quiet_s": quiet, "during_s": result.get("t", float("nan"))}


if __name__ == "__main__":
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--rate", type=float, default=400.0)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--jobs", type=int, default=200)
    ap.add_argument("--forms", default="0,1,2", help="0: no token, 1: forged on a live robot's key, 2: a ghost")
    a = ap.parse_args()
    main(a.rate, a.seconds, a.jobs, forms=tuple(int(f) for f in a.forms.split(",")))
