"""A loaded robot keeps to its loaded speed where the world steers it every physics step: its
final approach and its corners (Steering.law), not only between control ticks (Steering.commands).

A real pymunk world; each drive is a few simulated seconds, milliseconds of wall time.
"""

from __future__ import annotations

import math

from tendernet.sim2d.layout import load_layout
from tendernet.sim2d.world import RobotSpec, World

TOL = 0.02  # m/s: the joint's bounded force settles the body on its command within this


def _loaded(world: World, robot: str) -> None:
    world.work(robot, "pick", 1, "p", dwell_s=0.1)
    world.run_until_idle()
    assert world.robots[robot].load == 1


def _speeds(world: World, robot: str, target: tuple[float, float], cmd: str) -> list[tuple[float, float]]:
    """(distance to the target, body speed) after each physics step until the goto completes."""
    world.goto(robot, target, cmd)
    out = []
    body = world.robots[robot].body
    while world.robots[robot].mode != "idle":
        world.step()
        x, y = body.position
        out.append((math.hypot(target[0] - x, target[1] - y), math.hypot(*body.velocity)))
    assert [e.kind for e in world.events if e.cmd_id == cmd][-1] == "arrived"
    return out


def test_a_loaded_robot_drives_its_final_approach_at_its_loaded_speed():
    # accelerating at 4 m/s^2 it can brake from 1.5 m/s in 0.3 m: over the final 0.5 m, steered
    # every physics step, the speed limit binds, not the braking curve
    spec = RobotSpec("r", (0.0, 0.0), speed_empty=1.5, speed_loaded=1.0, accel=4.0)
    world = World(load_layout("open"), [spec], seed=1)
    _loaded(world, "r")
    trail = _speeds(world, "r", (6.0, 0.0), "g")
    final = [v for d, v in trail if d < World.FINE_FINAL_M]
    assert final and max(final) <= spec.speed_loaded + TOL  # not its empty 1.5 m/s
    assert max(final) >= spec.speed_loaded - 0.05  # at its limit there, not held back by braking

    empty = World(load_layout("open"), [spec], seed=1)  # the same drive empty: the limit is the load's
    final_empty = [v for d, v in _speeds(empty, "r", (6.0, 0.0), "g") if d < World.FINE_FINAL_M]
    assert max(final_empty) > spec.speed_loaded + 0.2


def test_a_loaded_robot_takes_its_corners_at_its_loaded_speed():
    # Table 7's robot (1.5 / 1.0 m/s, 1 m/s^2) across the paper's warehouse: the path turns
    # several times, and near each corner the robot is steered every physics step
    world = World(load_layout("paper-warehouse"), [RobotSpec("r", (6.0, 10.5))], seed=0)
    assert len(world.roadmap.path((6.0, 10.5), (40.0, 35.0))) > 3  # corners on the way
    _loaded(world, "r")
    trail = _speeds(world, "r", (40.0, 35.0), "g")
    assert max(v for _d, v in trail) <= 1.0 + TOL
