"""Issue 11, parts 5 and "what it must show": a warehouse shift with real processes (twin + 4 agents).

`tendernet orders generate` then `tendernet run ORDERS.jsonl --config paper-warehouse.toml
--layout paper-warehouse --json --keep K`, as a user types them; the twin's ground-truth
event log must show every ordered piece picked exactly once and every order placed at the
picking area, and the completion time at least the physical lower bound.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest

from tendernet.agent.runtime.shift import shift_report
from tendernet.agent.warehouse.catalogue import load_catalogue
from tendernet.agent.warehouse.jobs import fleet_limits, orders_jobs
from tendernet.agent.warehouse.storage import classified_storage
from tendernet.protocol.fleet import load_fleet
from tendernet.protocol.orders import read_orders
from tendernet.protocol.twinlog import read_events
from tendernet.sim2d.layout import load_layout
from tests.cli import run_cli

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
FLEET = ROOT / "deploy" / "fleets" / "paper-warehouse.toml"


def cli(*args: str, cwd: Path, timeout: float = 600) -> subprocess.CompletedProcess:
    return run_cli(*args, cwd=cwd, timeout=timeout)


def test_a_shift_of_generated_orders_runs_to_the_last_delivery_with_every_piece_picked_once(tmp_path):
    res = cli("orders", "generate", "--count", "6", "--seed", "7", "--rate", "2", "--out", "o.jsonl", cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    res = cli("run", "o.jsonl", "--config", str(FLEET), "--layout", "paper-warehouse", "--speedup", "60", "--json",
              "--keep", "K", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    data = json.loads(res.stdout)
    keep = tmp_path / "K"
    assert (keep / "report.json").exists() and (keep / "gantt.png").exists() and (keep / "frame-000.png").exists()
    orders = read_orders(tmp_path / "o.jsonl")
    assert data["delivered"] == data["orders"] == len(orders) and data["undelivered"] == []
    assert data["pieces_picked"] == data["pieces_placed"] == data["pieces_ordered"] == sum(
        ln.qty for o in orders for ln in o.lines)
    assert data["picks_repeated"] == 0
    assert data["completion_s"] >= data["lower_bound_s"] > 0
    # the same from the twin's log directly: each job's pick points once each, then one place at the picking area
    cat = load_catalogue()
    storage = classified_storage(cat, "paper-warehouse")
    fleet = load_fleet(FLEET)
    jobs = orders_jobs(orders, cat, storage, fleet_limits([dict(r.capabilities) for r in fleet.robots]))
    events = read_events(keep / "events.jsonl")
    pick = load_layout("paper-warehouse").zone("picking")
    for job in jobs:
        mine = [e for e in events if e.job_id == job.task.id and e.kind in ("pick", "place")]
        picks = [e for e in mine if e.kind == "pick"]
        places = [e for e in mine if e.kind == "place"]
        want = [job.task.pieces, *[s.pieces for s in job.task.stops[:-1]]]
        assert [e.pieces for e in picks] == want, job.task.id
        assert len(places) == 1 and places[0].pieces == job.pieces, job.task.id
        x, y = places[0].x, places[0].y
        assert pick.min[0] - 1 <= x <= pick.max[0] + 1 and pick.min[1] - 1 <= y <= pick.max[1] + 1, (x, y)
    rep = shift_report(events, orders, {j.task.id: j.order for j in jobs},
                       {o.id: 0.0 for o in orders}, [r.id for r in fleet.robots])
    assert rep.delivered == len(orders)
