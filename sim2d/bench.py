"""``tendernet bench-twin``: how fast the pymunk world runs, on one core.

Robots start at random aisle points of the paper's warehouse and drive between random
aisle points, picking at each; the figures are simulated seconds per wall second and per
CPU second of :meth:`World.step` (the twin server adds only message handling; CPU time
is what one core gives when the machine is shared), contacts per robot-hour, the peak
traced memory of the world and the process's resident memory.  ``control_hz`` set to
the physics rate steers every robot every physics step (the schedule before the control
was vectorised), for a ratio measured in the same run.
"""

from __future__ import annotations

import resource
import sys
import time
import tracemalloc

import numpy as np

from tendernet.sim2d.layout import Layout, load_layout
from tendernet.sim2d.world import RobotSpec, World


def free_points(layout: Layout, rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    """``n`` random points at least 0.3 m clear of every grown obstacle."""
    boxes = layout.boxes()
    out: list[tuple[float, float]] = []
    while len(out) < n:
        p = np.asarray(layout.origin) + rng.random(2) * layout.size
        if not ((p[0] > boxes[:, 0] - 0.3) & (p[0] < boxes[:, 2] + 0.3) & (p[1] > boxes[:, 1] - 0.3)
                & (p[1] < boxes[:, 3] + 0.3)).any():
            out.append((float(p[0]), float(p[1])))
    return out


_free_points = free_points  # the older name


def rss_mib() -> float:
    """Peak resident memory of this process so far (MiB)."""
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    return peak / 2**20 if sys.platform == "darwin" else peak / 2**10


def bench_twin(robots: int, sim_s: float = 120.0, seed: int = 0, control_hz: float | None = None) -> dict:
    layout = load_layout("paper-warehouse")
    rng = np.random.default_rng(seed)
    starts = free_points(layout, rng, robots)
    specs = [RobotSpec(id=f"R{k:02d}", start=s) for k, s in enumerate(starts)]
    tracemalloc.start()  # memory of building the world and a few seconds of it, traced apart
    probe = World(layout, specs, seed=seed, control_hz=control_hz)
    for _ in range(100):
        probe.step()
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    del probe
    world = World(layout, specs, seed=seed, control_hz=control_hz)
    goals = {rid: free_points(layout, rng, 50) for rid in world.robots}
    robots_list = list(world.robots.items())
    t0, c0 = time.perf_counter(), time.process_time()
    n = 0
    while world.time < sim_s:
        for rid, r in robots_list:
            if r.mode == "idle":
                n += 1
                if n % 2:
                    world.goto(rid, goals[rid][n % 50], f"c{n}")
                else:
                    world.work(rid, "pick", 1, f"c{n}")
        world.step()
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"robots": robots, "sim_s": world.time, "wall_s": wall, "sim_per_wall": world.time / wall,
            "cpu_s": cpu, "sim_per_cpu": world.time / max(cpu, 1e-9), "peak_mib": peak, "rss_mib": rss_mib(),
            "contacts": world.contacts, "contacts_per_robot_hour": world.contacts_per_robot_hour(), "commands": n}
