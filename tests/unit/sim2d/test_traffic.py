"""Narrow aisles: robots that meet head on or at a crossing all get through (the passing rule, traffic.py)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tendernet.sim2d import world as world_mod
from tendernet.sim2d.layout import decode_layout
from tendernet.sim2d.world import RobotSpec, World


def _layout(doc: dict):
    return decode_layout(json.dumps({"robot_radius": 0.45, **doc}).encode())


# One aisle 1.2 m wide between two 12 m shelves: room for one 0.9 m robot, not two.
AISLE = {"name": "aisle", "size": [20.0, 9.2], "obstacles": [
    {"id": "low", "min": [4.0, 0.0], "max": [16.0, 4.0]}, {"id": "high", "min": [4.0, 5.2], "max": [16.0, 9.2]}]}

# Four blocks leave a + of two 1.2 m aisles, open at their ends onto a 2 m perimeter road.
CROSS = {"name": "cross", "size": [19.2, 19.2], "obstacles": [
    {"id": "sw", "min": [2.0, 2.0], "max": [9.0, 9.0]}, {"id": "se", "min": [10.2, 2.0], "max": [17.2, 9.0]},
    {"id": "nw", "min": [2.0, 10.2], "max": [9.0, 17.2]}, {"id": "ne", "min": [10.2, 10.2], "max": [17.2, 17.2]}]}


def _run(world: World, goals: dict[str, tuple[float, float]], limit_s: float) -> dict[str, float]:
    """Send every robot to its goal; the simulated time each arrived (missing: it never did)."""
    for rid, goal in goals.items():
        world.goto(rid, goal, f"go-{rid}")
    while world.time < limit_s and any(r.mode != "idle" for r in world.robots.values()):
        world.step()
    return {e.robot: e.t for e in world.events if e.kind == "arrived"}


def _near(world: World, rid: str, goal) -> bool:
    """It arrived at its goal (it may have made way for another since: idle robots do)."""
    at = [(e.x, e.y) for e in world.events if e.kind == "arrived" and e.robot == rid]
    return bool(at) and float(np.hypot(*(np.array(at[-1]) - goal))) < 0.1


def test_two_robots_meeting_head_on_in_a_one_robot_aisle_both_arrive():
    world = World(_layout(AISLE), [RobotSpec("a", (5.0, 4.6)), RobotSpec("b", (15.0, 4.6))], seed=0)
    goals = {"a": (18.5, 2.0), "b": (1.5, 7.0)}
    arrived = _run(world, goals, 120.0)
    assert set(arrived) == {"a", "b"}, world.events[-5:]
    assert all(_near(world, rid, g) for rid, g in goals.items())
    # bounded: each is late by less than backing out of the aisle and waiting costs (the aisle is 12 m)
    assert max(arrived.values()) < 60.0
    assert any(e.kind == "yield" and e.robot == "b" and e.other == "a" for e in world.events)  # b made way


def test_a_robot_standing_idle_in_the_aisle_makes_way():
    world = World(_layout(AISLE), [RobotSpec("a", (2.0, 4.6)), RobotSpec("z", (10.0, 4.6))], seed=0)
    arrived = _run(world, {"a": (18.0, 4.6)}, 120.0)
    assert "a" in arrived and arrived["a"] < 60.0


def test_four_robots_at_a_crossing_of_narrow_aisles_all_arrive():
    world = World(_layout(CROSS), [RobotSpec("n", (9.6, 16.0)), RobotSpec("s", (9.6, 3.2)),
                                   RobotSpec("e", (16.0, 9.6)), RobotSpec("w", (3.2, 9.6))], seed=0)
    goals = {"n": (9.6, 0.8), "s": (9.6, 18.4), "e": (0.8, 9.6), "w": (18.4, 9.6)}
    arrived = _run(world, goals, 240.0)
    assert set(arrived) == set(goals), [e for e in world.events if e.kind != "contact"][-8:]
    assert all(_near(world, rid, g) for rid, g in goals.items())
    assert max(arrived.values()) < 150.0


@pytest.mark.parametrize("layout", [AISLE])
def test_without_the_passing_rule_the_aisle_deadlocks(monkeypatch, layout):
    """The mechanism is what makes the tests above pass: with nobody making way, they stall."""
    monkeypatch.setattr(world_mod.World, "_make_way", lambda self, r, thems, pos: None)
    monkeypatch.setattr(world_mod.World, "MAX_WAIT_S", 1e9)
    world = World(_layout(layout), [RobotSpec("a", (5.0, 4.6)), RobotSpec("b", (15.0, 4.6))], seed=0)
    arrived = _run(world, {"a": (18.5, 2.0), "b": (1.5, 7.0)}, 120.0)
    assert set(arrived) != {"a", "b"}


def test_contacts_are_counted_per_robot_and_per_robot_hour():
    world = World(_layout(AISLE), [RobotSpec("a", (5.0, 4.6)), RobotSpec("b", (5.85, 4.6))], seed=0)
    for _ in range(20):
        world.step()
    assert world.contacts >= 1 and world.robots["a"].contacts == world.robots["b"].contacts == world.contacts
    assert world.contacts_per_robot_hour() == pytest.approx(world.contacts / (2 * world.time / 3600.0))


def test_the_older_command_has_priority_whatever_the_ids():
    """Priority ages: a robot that was sent first is not made to give way for ever by smaller ids."""
    world = World(_layout(AISLE), [RobotSpec("a", (15.0, 4.6)), RobotSpec("z", (5.0, 4.6))], seed=0)
    world.goto("z", (18.5, 2.0), "go-z")
    for _ in range(4):
        world.step()
    arrived = _run(world, {"a": (1.5, 7.0)}, 120.0)
    assert set(arrived) == {"a", "z"}
    assert any(e.kind == "yield" and e.robot == "a" and e.other == "z" for e in world.events)  # a made way
    assert arrived["z"] < arrived["a"]  # z went straight through
