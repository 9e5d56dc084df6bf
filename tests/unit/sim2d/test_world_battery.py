"""The twin's battery: ground truth drained by what each body does, charged only at a free charger."""

from __future__ import annotations

import pytest

from tendernet.protocol.energy import BatterySettings, drain_per_s
from tendernet.sim2d.layout import load_layout
from tendernet.sim2d.world import PIECE_KG, RobotSpec, World

BAT = BatterySettings(life_empty_h=1.0, life_full_h=0.5, max_load_kg=10.0, arm_factor=2.0, idle_factor=0.5,
                      charge_per_h=36.0, initial=0.5, reserve=0.1, low=0.2)
CHARGERS = [(16.5, 39.5), (19.5, 39.5)]


def _world(*starts, battery=BAT) -> World:
    return World(load_layout("paper-warehouse"), [RobotSpec(f"r{k}", s) for k, s in enumerate(starts)], seed=0,
                 battery=battery)


def _run(world: World, seconds: float) -> None:
    end = world.time + seconds
    while world.time < end - 1e-9:
        world.step()


def test_no_battery_no_soc():
    world = _world((16.5, 39.5), battery=None)
    _run(world, 1.0)
    assert world.soc("r0") is None and world.state("r0").soc is None


def test_idle_arm_and_driving_drain_at_the_model_rates():
    world = _world((16.5, 39.5))
    _run(world, 10.0)
    assert world.soc("r0") == pytest.approx(0.5 - 10 * drain_per_s(BAT, "idle"), abs=1e-6)
    s0 = world.soc("r0")
    dwell = world.work("r0", "pick", 2, "p")
    _run(world, dwell + 0.01)
    arm = s0 - world.soc("r0")
    assert arm == pytest.approx(dwell * drain_per_s(BAT, "arm"), rel=0.02)
    s1, t1 = world.soc("r0"), world.time
    world.goto("r0", (16.5, 34.0), "g")  # loaded (2 pieces on board)
    world.run_until_idle(60)
    took = world.time - t1
    assert world.soc("r0") == pytest.approx(s1 - took * drain_per_s(BAT, "drive", 2 * PIECE_KG), rel=0.02)
    assert drain_per_s(BAT, "drive", 2 * PIECE_KG) > drain_per_s(BAT, "drive") > drain_per_s(BAT, "idle")
    assert world.state("r0").soc == pytest.approx(world.soc("r0"))
    assert world.energy_used("r0") == pytest.approx(0.5 - world.soc("r0"), abs=1e-9)


def test_charging_at_a_charger_fills_the_battery_and_logs_charge_then_charged():
    world = _world(CHARGERS[0])
    span = world.charge("r0", "c1")
    assert span == pytest.approx(0.5 / (36.0 / 3600.0))
    assert world.state("r0").mode == "dwell"
    _run(world, 10.0)
    assert world.soc("r0") > 0.5
    done = []
    while not done:
        done = world.step()
    assert [e.kind for e in done] == ["charged"]
    assert world.soc("r0") == pytest.approx(1.0, abs=1e-4)  # full, then one step idle
    kinds = [e.kind for e in world.events if e.cmd_id == "c1"]
    assert kinds == ["charge", "charged"]
    assert world.events[0].charger == 0 and world.events[0].soc == pytest.approx(0.5)


def test_charge_is_refused_away_from_a_charger_and_at_an_occupied_one():
    world = _world((30.0, 36.0), CHARGERS[1], (19.9, 39.9))
    with pytest.raises(ValueError, match="not at a charger"):
        world.charge("r0", "c0")
    world.charge("r1", "c1")
    with pytest.raises(ValueError, match="occupied by r1"):
        world.charge("r2", "c2")
    world.cancel("r1")  # the charger is free again
    world.charge("r2", "c2")


def test_a_body_at_zero_stops_and_takes_nothing_but_charge():
    bat = BatterySettings(life_empty_h=0.001, life_full_h=0.001, initial=0.01, reserve=0.0, low=0.0)  # 3.6 s full
    world = _world((30.0, 36.0), battery=bat)
    world.goto("r0", (45.0, 36.0), "g")
    events = []
    for _ in range(40):
        events += world.step()
    assert world.soc("r0") == 0.0 and world.soc_min("r0") == 0.0
    assert [e.kind for e in events] == ["empty"] and events[0].cmd_id == "g"
    assert world.state("r0").mode == "idle"
    with pytest.raises(ValueError, match="battery empty"):
        world.goto("r0", (40.0, 36.0), "g2")
    _run(world, 2.0)
    assert world.soc("r0") == 0.0  # never below zero
