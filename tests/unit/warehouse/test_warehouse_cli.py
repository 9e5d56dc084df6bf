"""`tendernet orders generate`, `tendernet orders jobs` and `experiment fig13`: results, and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.cli import main
from tendernet.agent.planner import plan_instance
from tendernet.protocol.orders import read_orders
from tests.cli import one_line_error

FLEET = str(Path(__file__).resolve().parents[3] / "deploy" / "fleets" / "paper-warehouse.toml")


def test_generate_then_jobs_then_plan(tmp_path, capsys):
    orders = tmp_path / "o.jsonl"
    assert main(["orders", "generate", "--count", "20", "--seed", "7", "--out", str(orders)]) == 0
    assert len(read_orders(orders)) == 20
    inst_path = tmp_path / "o.json"
    assert main(["orders", "jobs", str(orders), "--config", FLEET, "--out", str(inst_path)]) == 0
    assert "20 orders -> 20 jobs" in capsys.readouterr().out
    inst = load_instance(str(inst_path))
    assert inst.layout == "paper-warehouse" and [r.id for r in inst.robots] == ["CR1", "CR2", "CR3", "CR4"]
    assert all(t.stops and t.kind == "pick" for t in inst.tasks)
    plan, _, _ = plan_instance(inst, "auction")
    assert not plan.unassigned and sum(len(r) for r in plan.routes.values()) == 20
    assert main(["plan", str(inst_path), "--method", "auction"]) == 0


def test_poisson_arrivals_from_the_command_line(tmp_path):
    orders = tmp_path / "o.jsonl"
    assert main(["orders", "generate", "-n", "30", "--rate", "2", "--out", str(orders)]) == 0
    times = [o.arrival_s for o in read_orders(orders)]
    assert times == sorted(times) and times[-1] > 0


def _write(tmp_path, name: str, text: str) -> str:
    path = tmp_path / name
    path.write_text(text)
    return str(path)


@pytest.mark.parametrize("args, needle", [
    (("orders", "generate", "--count", "0", "--out", "x.jsonl"), "--count"),
    (("orders", "generate", "--count", "5", "--rate", "-1", "--out", "x.jsonl"), "--rate"),
    (("orders", "generate", "--count", "5"), "--out"),
    (("orders", "generate", "--count", "5", "--out", "x.jsonl", "--catalogue", "nope.json"), "nope.json"),
    (("orders", "jobs", "missing.jsonl", "--config", FLEET, "--out", "x.json"), "missing.jsonl: cannot read"),
    (("orders", "frobnicate",), "No such command"),
])
def test_orders_mistakes_are_one_line(capsys, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    assert needle in one_line_error(capsys, *args)


def test_a_bad_order_file_names_its_line_and_field(capsys, tmp_path):
    good = '{"id": "o1", "lines": [{"sku": "E2E-X5ME1"}]}\n'
    path = _write(tmp_path, "o.jsonl", good + '{"id": "o2", "lines": [{"sku": "NOPE-1"}]}\n')
    line = one_line_error(capsys, "orders", "jobs", path, "--config", FLEET, "--out", str(tmp_path / "x.json"))
    assert "o.jsonl:2: unknown SKU 'NOPE-1' - at `$.lines[0].sku`" in line
    path = _write(tmp_path, "q.jsonl", '{"id": "o1", "lines": [{"sku": "E2E-X5ME1", "qty": -2}]}\n')
    line = one_line_error(capsys, "orders", "jobs", path, "--config", FLEET, "--out", str(tmp_path / "x.json"))
    assert "q.jsonl:1:" in line and "$.lines[0].qty" in line


def test_jobs_needs_a_fleet_with_carrying_capabilities(capsys, tmp_path):
    orders = _write(tmp_path, "o.jsonl", '{"id": "o1", "lines": [{"sku": "E2E-X5ME1"}]}\n')
    out = str(tmp_path / "x.json")
    assert "--config" in one_line_error(capsys, "orders", "jobs", orders, "--out", out)
    fleet = _write(tmp_path, "f.toml", 'name = "f"\n[[robots]]\nid = "r"\nstart = [16, 40]\n'
                                       'listen = "tcp/127.0.0.1:7999"\ncapabilities = { move = 1 }\n')
    assert "payload_kg" in one_line_error(capsys, "orders", "jobs", orders, "--config", fleet, "--out", out)
    assert "nope" in one_line_error(capsys, "orders", "jobs", orders, "--config", FLEET, "--out", out,
                                    "--layout", "nope")
    empty = _write(tmp_path, "e.jsonl", "\n")
    assert "no orders" in one_line_error(capsys, "orders", "jobs", empty, "--config", FLEET, "--out", out)


def test_a_bad_catalogue_on_the_command_line_names_its_path(capsys, tmp_path):
    bad = _write(tmp_path, "cat.json", json.dumps({"name": "c", "categories": [{"id": "a", "share": 1}],
                                                   "skus": [{"id": "x", "category": "b", "size_mm": [1, 1, 1],
                                                             "mass_kg": 1, "pick_s": 5}]}))
    line = one_line_error(capsys, "orders", "generate", "-n", "3", "--out", str(tmp_path / "o.jsonl"),
                          "--catalogue", bad)
    assert "cat.json" in line and "$.skus[0].category" in line


@pytest.mark.slow
def test_figure_13_writes_its_numbers_and_plot(tmp_path):
    from tendernet.agent.warehouse.experiment import fig13

    data = fig13(tmp_path, seeds=2, quiet=True, counts=(4, 8), generations=2)
    assert (tmp_path / "fig13.png").stat().st_size > 10_000
    saved = json.loads((tmp_path / "fig13.json").read_text())
    assert saved["orders"] == [4, 8] and saved["seeds"] == 2
    for name in ("AGA-CNP", "SGA-CNP", "traditional auction"):
        mean = data["completion_s"][name]["mean"]
        assert mean[1] > mean[0]  # more orders take longer
        assert all(r >= 1.0 for r in data["ratio_to_bound"][name])  # never below the bound
    assert data["lower_bound_s"]["mean"][1] > data["lower_bound_s"]["mean"][0]
