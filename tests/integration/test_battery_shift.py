"""Issue 11 part 4: a shift with a small battery (real processes: the twin and 4 agents).

The fleet file is deploy/fleets/paper-warehouse.toml with a battery of a few simulated
minutes: every robot must charge at least once, every job be delivered exactly once (one
place per job in the twin's log, every piece picked once), and no state of charge fall
below zero (the twin's record).
"""

from __future__ import annotations

import json
import re
import subprocess
from pathlib import Path

import pytest

from tendernet.protocol.twinlog import read_events, read_record
from tests.cli import run_cli

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
FLEET = ROOT / "deploy" / "fleets" / "paper-warehouse.toml"
SMALL = """[battery]
life_empty_h = 0.3
life_full_h = 0.2
charge_per_h = 12.0
initial = 1.0
reserve = 0.25
low = 0.45
"""


def small_battery_fleet(out: Path) -> Path:
    text = FLEET.read_text()
    text, n = re.subn(r"\[battery\]\n(?:[^\[\n][^\n]*\n|\n)*?(?=\n*#|\n*\[)", SMALL, text, count=1)
    assert n == 1
    out.write_text(text)
    return out


def cli(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return run_cli(*args, cwd=cwd, timeout=timeout)


def test_a_shift_with_a_small_battery_charges_every_robot_and_loses_no_job(tmp_path):
    fleet = small_battery_fleet(tmp_path / "fleet.toml")
    assert "life_empty_h = 0.3" in fleet.read_text() and "16.5" not in fleet.read_text().split("[battery]")[1][:80]
    res = cli("orders", "generate", "--count", "12", "--seed", "3", "--rate", "6", "--out", "o.jsonl", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    res = cli("run", "o.jsonl", "--config", str(fleet), "--layout", "paper-warehouse", "--speedup", "60", "--json",
              "--keep", "K", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    data = json.loads(res.stdout)
    keep = tmp_path / "K"
    assert (keep / "soc.png").exists()
    assert data["delivered"] == data["orders"] and data["undelivered"] == []
    assert data["pieces_picked"] == data["pieces_placed"] == data["pieces_ordered"]
    assert data["picks_repeated"] == 0
    events = read_events(keep / "events.jsonl")
    robots = sorted(data["charges"])
    assert len(robots) == 4
    # every robot charged at least once, after work (it starts full): the twin's log, charge then charged
    first_place = {rid: min(e.t for e in events if e.robot == rid and e.kind == "place") for rid in robots}
    for rid in robots:
        assert any(e.robot == rid and e.kind == "charge" and e.t > first_place[rid] for e in events), rid
    for rid in robots:
        assert any(e.robot == rid and e.kind == "charged" for e in events), (rid, data["charges"])
    assert all(n >= 1 for n in data["charges"].values())
    # every job placed exactly once
    places: dict[str, int] = {}
    for e in events:
        if e.kind == "place":
            places[e.job_id] = places.get(e.job_id, 0) + 1
    assert places and all(n == 1 for n in places.values()), places
    assert data["jobs"] == len(places)
    # nobody ran empty, nobody went below zero
    assert not [e for e in events if e.kind == "empty"]
    record = read_record(keep / "record.json")
    assert record.soc and all(s >= 0.0 for series in record.soc.values() for _, s in series)
    assert all(v >= 0.0 for v in data["soc_min"].values())
    assert all(v > 0.0 for v in data["energy_used"].values())
