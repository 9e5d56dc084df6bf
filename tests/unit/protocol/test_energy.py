"""The shared battery model (protocol/energy.py): Table 7's figures, and the fleet file's [battery]."""

from __future__ import annotations

import math

import pytest

from tendernet.protocol.energy import BatterySettings, can_afford, charge_time_s, drain_per_s, job_energy
from tendernet.protocol.fleet import FleetError, load_fleet

B = BatterySettings()


def test_driving_empty_and_at_full_load_lasts_what_table_7_says():
    assert 1.0 / drain_per_s(B, "drive", 0.0) / 3600 == pytest.approx(16.5)
    assert 1.0 / drain_per_s(B, "drive", 300.0) / 3600 == pytest.approx(9.5)
    assert 1.0 / drain_per_s(B, "drive", 1e6) / 3600 == pytest.approx(9.5)  # beyond the maximum: capped
    half = drain_per_s(B, "drive", 150.0)
    assert drain_per_s(B, "drive", 0.0) < half < drain_per_s(B, "drive", 300.0)


def test_the_arm_idle_and_charging():
    empty = drain_per_s(B, "drive", 0.0)
    assert drain_per_s(B, "arm") == pytest.approx(B.arm_factor * empty)
    assert drain_per_s(B, "idle") == pytest.approx(B.idle_factor * empty)
    assert drain_per_s(B, "charge") < 0
    assert charge_time_s(B, 0.0) == pytest.approx(1800.0)  # 2 full charges per hour
    assert charge_time_s(B, 0.9, 0.5) == 0.0


def test_a_job_costs_its_driving_and_its_arm_time_and_the_reserve_is_kept():
    e = job_energy(B, drive_empty_s=600.0, drive_loaded_s=600.0, arm_s=60.0, load_kg=300.0)
    expected = 600 / (16.5 * 3600) + 600 / (9.5 * 3600) + 60 / (16.5 * 3600)
    assert e == pytest.approx(expected)
    assert can_afford(B, 0.5, 0.35) and not can_afford(B, 0.5, 0.36)
    assert math.isfinite(job_energy(B, 1e300, -5.0, 1e300))  # hostile numbers stay finite


@pytest.mark.parametrize("section, where", [
    ("life_empty_h = 1.0\nlife_full_h = 2.0", "$.battery"),
    ("reserve = 0.5\nlow = 0.2", "$.battery"),
    ("reserve = 1.5", "$.battery.reserve"),
    ("charge_per_h = -1", "$.battery.charge_per_h"),
    ("life_empty_h = nan", "$.battery.life_empty_h"),
    ("capacity = 3", "capacity"),
])
def test_a_bad_battery_section_is_one_line_naming_its_path(tmp_path, section, where):
    path = tmp_path / "f.toml"
    path.write_text(f'name = "b"\n[battery]\n{section}\n[[robots]]\nid = "R1"\nstart = [0, 0]\n'
                    'listen = "tcp/127.0.0.1:7999"\n')
    with pytest.raises(FleetError) as info:
        load_fleet(path)
    assert where in str(info.value) and "\n" not in str(info.value)


def test_a_fleet_without_a_battery_section_has_no_battery_accounting(tmp_path):
    path = tmp_path / "f.toml"
    path.write_text('name = "b"\n[[robots]]\nid = "R1"\nstart = [0, 0]\nlisten = "tcp/127.0.0.1:7999"\n')
    assert load_fleet(path).battery is None
    path.write_text('name = "b"\n[battery]\nlife_empty_h = 0.1\nlife_full_h = 0.05\n[[robots]]\nid = "R1"\n'
                    'start = [0, 0]\nlisten = "tcp/127.0.0.1:7999"\n')
    assert load_fleet(path).battery == BatterySettings(life_empty_h=0.1, life_full_h=0.05)
