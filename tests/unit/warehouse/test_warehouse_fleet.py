"""deploy/fleets/paper-warehouse.toml: the paper's four composite robots (Table 7) on paper-warehouse."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tendernet.agent.costs import roadmap
from tendernet.agent.warehouse.experiment import PAPER_ROBOTS
from tendernet.protocol.fleet import load_fleet
from tendernet.sim2d.layout import load_layout

FLEET = Path(__file__).resolve().parents[3] / "deploy" / "fleets" / "paper-warehouse.toml"


def test_the_warehouse_fleet_file_loads_with_table_7_s_robots():
    cfg = load_fleet(FLEET)
    assert cfg.name == "paper-warehouse" and len(cfg.robots) == 4
    assert cfg.twin.layout == "paper-warehouse" and cfg.twin.listen is not None
    assert cfg.driver_of(cfg.robots[0].id).kind == "twin"
    for r in cfg.robots:
        assert r.speed == 1.5 and r.speed_loaded == 1.0  # Table 7: no-load 1.5 m/s, loaded 1.0 m/s
        assert r.listen.startswith("tcp/127.0.0.1:")
        assert {"pick", "payload_kg", "tote_l"} <= set(r.capabilities)
    assert len({r.listen for r in cfg.robots} | {cfg.twin.listen}) == 5


def test_the_robots_start_in_the_charging_area_at_free_points():
    cfg = load_fleet(FLEET)
    zone = load_layout("paper-warehouse").zone("charging")
    boxes = roadmap("paper-warehouse").boxes
    for r in cfg.robots:
        x, y = r.start
        assert zone.min[0] <= x <= zone.max[0] and zone.min[1] <= y <= zone.max[1], r.id
        assert not np.any((x > boxes[:, 0]) & (x < boxes[:, 2]) & (y > boxes[:, 1]) & (y < boxes[:, 3]))


def test_figure_13_uses_the_fleet_file_s_robots():
    cfg = load_fleet(FLEET)
    got = [(r.id, tuple(r.start), r.speed, dict(r.capabilities)) for r in cfg.robots]
    assert got == [(r.id, tuple(r.start), r.speed, dict(r.capabilities)) for r in PAPER_ROBOTS]


def test_the_battery_is_table_7_s():
    cfg = load_fleet(FLEET)
    assert cfg.battery is not None
    assert (cfg.battery.life_empty_h, cfg.battery.life_full_h, cfg.battery.max_load_kg) == (16.5, 9.5, 300.0)
