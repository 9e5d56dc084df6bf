"""A whole warehouse shift (twin plus one agent process per robot, customer orders fed on the
twin's clock) at 4 / 10 / 20 robots: simulated seconds per wall second, and how the shift went.

    python tests/benchmarks/bench_shift.py [--robots 4,10,20] [--orders-per-robot 3] [--speedup 10000]

The fleet is ``deploy/fleets/paper-warehouse.toml``'s robot (Table 7's speeds, its payload
and tote, its battery) repeated, starting at seeded free points of ``paper-warehouse``
at least 1.5 m apart; the orders are generated (seed 0), all at t = 0.  The twin's clock
runs as fast as it goes (``--speedup``): what the table shows is the throughput of the
whole system on this machine, start-up included, as ``tendernet bench-twin``'s whole runs
do for point tasks.  Heavy: run it under the shared lock.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import msgspec
import numpy as np

from tendernet.agent.warehouse.catalogue import load_catalogue
from tendernet.agent.warehouse.generate import generate_orders
from tendernet.agent.warehouse.shiftrun import run_shift
from tendernet.protocol.fleet import load_fleet
from tendernet.sim2d.bench import free_points
from tendernet.sim2d.layout import load_layout

FLEET = Path(__file__).resolve().parents[2] / "deploy" / "fleets" / "paper-warehouse.toml"


def starts(n: int, rng: np.random.Generator, apart_m: float = 1.5) -> list[tuple[float, float]]:
    """``n`` free points of the layout, pairwise at least ``apart_m`` apart (bounded tries)."""
    layout = load_layout("paper-warehouse")
    out: list[tuple[float, float]] = []
    for p in free_points(layout, rng, 200 * n):
        if all(math.dist(p, q) >= apart_m for q in out):
            out.append((round(p[0], 2), round(p[1], 2)))
            if len(out) == n:
                return out
    raise SystemExit(f"could not place {n} robots {apart_m} m apart")


def fleet_of(n: int, seed: int):
    base = load_fleet(FLEET)
    proto = base.robots[0]
    robots = [msgspec.structs.replace(proto, id=f"CR{k + 1:02d}", start=s)
              for k, s in enumerate(starts(n, np.random.default_rng(seed)))]
    return msgspec.structs.replace(base, robots=robots)


def one(n: int, orders_per_robot: int, speedup: float, seed: int = 0) -> dict:
    cfg = fleet_of(n, seed)
    orders = generate_orders(load_catalogue(), orders_per_robot * n, np.random.default_rng(seed))
    t0 = time.perf_counter()
    run = run_shift(orders, cfg, "paper-warehouse", speedup=speedup, timeout_s=600.0)
    wall = time.perf_counter() - t0
    r = run.report
    end = max(r.completion_s, 1e-9)
    return {"robots": n, "orders": len(orders), "jobs": run.jobs, "wall_s": wall, "completion_s": r.completion_s,
            "sim_per_wall": r.completion_s / wall, "delivered": r.delivered,
            "ratio": r.completion_s / run.lower_bound_s,
            "contacts_per_robot_hour": r.contacts / (n * end / 3600.0)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", default="4,10,20")
    ap.add_argument("--orders-per-robot", type=int, default=3)
    ap.add_argument("--speedup", type=float, default=10_000.0)
    args = ap.parse_args()
    print(f"{'robots':>6} {'orders':>6} {'jobs':>5} {'wall s':>7} {'shift sim s':>11} {'sim s / wall s':>14} "
          f"{'delivered':>9} {'x bound':>7} {'contacts/robot-h':>16}")
    for n in (int(x) for x in args.robots.split(",")):
        r = one(n, args.orders_per_robot, args.speedup)
        print(f"{r['robots']:6d} {r['orders']:6d} {r['jobs']:5d} {r['wall_s']:7.1f} {r['completion_s']:11.0f} "
              f"{r['sim_per_wall']:14.1f} {r['delivered']:9d} {r['ratio']:7.2f} {r['contacts_per_robot_hour']:16.1f}",
              flush=True)


if __name__ == "__main__":
    main()
