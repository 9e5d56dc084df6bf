"""The pymunk world on its own (no network): motion bounds, arm dwell, shelves, determinism."""

from __future__ import annotations

import numpy as np
import pytest

from tendernet.sim2d.layout import load_layout
from tendernet.sim2d.roadmap import segments_blocked
from tendernet.sim2d.world import RobotSpec, World


def _drive(world: World, robot: str, target, cmd: str) -> float:
    t0 = world.time
    world.goto(robot, target, cmd)
    world.run_until_idle(300)
    assert [e.kind for e in world.events if e.cmd_id == cmd][-1] == "arrived"
    return world.time - t0


def test_travel_time_is_bounded_below_by_path_over_speed_and_close_to_it():
    world = World(load_layout("paper-warehouse"), [RobotSpec("r", (6.0, 10.5))], seed=0)
    length = world.roadmap.distances(np.array([[6.0, 10.5], [40.0, 35.0]]))[0, 1]
    took = _drive(world, "r", (40.0, 35.0), "c1")
    bound = length / 1.5
    assert took >= bound
    assert took <= bound + 4.5  # + about 1.5 s to reach speed, 2 s to stop gently, the turns


def test_loaded_robots_drive_slower_and_dwell_is_5_to_8_s_per_piece():
    world = World(load_layout("open"), [RobotSpec("r", (0.0, 0.0))], seed=1)
    dwell = world.work("r", "pick", 3, "p")
    world.run_until_idle()
    assert 15.0 <= dwell <= 24.0
    assert [e.kind for e in world.events][-1] == "done"
    assert world.robots["r"].load == 3
    loaded = _drive(world, "r", (10.0, 0.0), "g1")
    world.work("r", "place", 3, "q")
    world.run_until_idle()
    assert world.robots["r"].load == 0
    empty = _drive(world, "r", (0.0, 0.0), "g2")
    assert loaded > empty * 1.3  # 1.0 m/s loaded vs 1.5 m/s empty (Table 7)


def test_the_chassis_holds_still_during_arm_work():
    world = World(load_layout("open"), [RobotSpec("r", (3.0, 3.0))], seed=2)
    world.work("r", "pick", 1, "p")
    for _ in range(40):
        world.step()
        assert np.hypot(*world.robots["r"].body.position - np.array([3.0, 3.0])) < 1e-6


def test_no_robot_drives_through_a_shelf_and_contacts_are_reported():
    layout = load_layout("paper-warehouse")
    world = World(layout, [RobotSpec(f"r{k}", (6.0 + 8.4 * k, 10.5)) for k in range(4)], seed=3)
    trails = {rid: [] for rid in world.robots}
    for k, rid in enumerate(world.robots):
        world.goto(rid, (6.0 + 8.4 * (3 - k), 33.5), f"c{k}")  # crossing paths through the aisles
    for _ in range(4000):
        world.step()
        for rid, r in world.robots.items():
            trails[rid].append(tuple(r.body.position))
        if all(r.mode == "idle" for r in world.robots.values()):
            break
    shelves = layout.boxes(0.0)
    for rid, pts in trails.items():
        xy = np.array(pts)
        assert not segments_blocked(xy[:-1], xy[1:], shelves).any(), rid
    assert all(r.mode == "idle" for r in world.robots.values())
    assert world.contacts == sum(1 for e in world.events if e.kind == "contact")


def test_the_world_is_deterministic_for_a_seed():
    def run(seed):
        w = World(load_layout("open"), [RobotSpec("a", (0.0, 0.0)), RobotSpec("b", (5.0, 5.0))], seed=seed)
        w.goto("a", (10.0, 2.0), "x")
        w.work("b", "pick", 2, "y")
        w.run_until_idle()
        return [(e.t, e.kind, round(e.x, 6)) for e in w.events]

    assert run(7) == run(7)
    assert run(7) != run(8)  # the dwell is seeded


def test_offline_planning_prices_paths_around_shelves():
    from tendernet.agent.planner import plan_instance
    from tendernet.protocol.instance import Instance, Robot, Task

    inst = Instance(name="around", layout="paper-warehouse", robots=[Robot(id="r", start=(6.0, 10.5), speed=1.5)],
                    tasks=[Task(id="t", at=(6.0, 15.5))])
    plan, _, _ = plan_instance(inst, "aga-cnp")
    assert plan.total_distance > 5.0 + 1.0  # the straight line crosses shelf S01
    assert plan.total_distance == pytest.approx(
        World(load_layout("paper-warehouse"), [RobotSpec("r", (6.0, 10.5))]).roadmap.distances(
            np.array([[6.0, 10.5], [6.0, 15.5]]))[0, 1], rel=1e-6)


def test_a_goto_to_where_the_robot_stands_completes_through_step():
    """The twin server publishes only what step() returns: a zero-length goto must come back there."""
    world = World(load_layout("open"), [RobotSpec("r", (3.0, 3.0))], seed=0)
    world.goto("r", (3.0, 3.0), "here")
    done = []
    for _ in range(5):
        done += world.step()
    assert [(e.kind, e.cmd_id) for e in done] == [("arrived", "here")]
    assert [e.kind for e in world.events] == ["goto", "arrived"]
