"""``tendernet bench-twin``: how fast the pymunk world runs, on one core.

Robots start in the parking area of the paper's warehouse and drive between random
aisle points, picking at each; the figure is simulated seconds per wall second of
:meth:`World.step` (the twin server adds only message handling), plus the peak traced
memory of the world.
"""

from __future__ import annotations

import time
import tracemalloc

import numpy as np

from tendernet.sim2d.layout import load_layout
from tendernet.sim2d.world import RobotSpec, World


def _free_points(layout, rng: np.random.Generator, n: int) -> list[tuple[float, float]]:
    boxes = layout.boxes()
    out: list[tuple[float, float]] = []
    while len(out) < n:
        p = rng.random(2) * layout.size
        if not ((p[0] > boxes[:, 0] - 0.3) & (p[0] < boxes[:, 2] + 0.3) & (p[1] > boxes[:, 1] - 0.3)
                & (p[1] < boxes[:, 3] + 0.3)).any():
            out.append((float(p[0]), float(p[1])))
    return out


def bench_twin(robots: int, sim_s: float = 120.0, seed: int = 0) -> dict:
    layout = load_layout("paper-warehouse")
    rng = np.random.default_rng(seed)
    starts = _free_points(layout, rng, robots)
    specs = [RobotSpec(id=f"R{k:02d}", start=s) for k, s in enumerate(starts)]
    tracemalloc.start()  # memory of building the world and a few seconds of it, traced apart
    probe = World(layout, specs, seed=seed)
    for _ in range(100):
        probe.step()
    peak = tracemalloc.get_traced_memory()[1] / 2**20
    tracemalloc.stop()
    del probe
    world = World(layout, specs, seed=seed)
    goals = {rid: _free_points(layout, rng, 50) for rid in world.robots}
    t0 = time.perf_counter()
    n = 0
    while world.time < sim_s:
        for rid, r in world.robots.items():
            if r.mode == "idle":
                n += 1
                if n % 2:
                    world.goto(rid, goals[rid][n % 50], f"c{n}")
                else:
                    world.work(rid, "pick", 1, f"c{n}")
        world.step()
    wall = time.perf_counter() - t0
    return {"robots": robots, "sim_s": world.time, "wall_s": wall, "sim_per_wall": world.time / wall,
            "peak_mib": peak, "contacts": world.contacts, "commands": n}
