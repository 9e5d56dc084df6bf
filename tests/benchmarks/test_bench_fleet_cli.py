"""`tendernet bench-fleet` prints its figures, histograms and (with --sweep) one table row per point."""

from __future__ import annotations

import json

from typer.testing import CliRunner

import tendernet.agent.bench.fleet as bf
from tendernet.agent.cli import app
from tests.benchmarks.test_bench_fleet_output import _result


def test_one_run_prints_both_histograms_and_writes_the_json_and_png(tmp_path, monkeypatch):
    asked = []
    monkeypatch.setattr(bf, "bench_fleet", lambda n, m, seed, drop, **kw: asked.append(kw) or _result(n, m))
    args = ["bench-fleet", "--json", str(tmp_path / "r.json"), "--plot", str(tmp_path / "h.png")]
    out = CliRunner().invoke(app, args)
    assert out.exit_code == 0, out.output
    assert asked == [{"awards_per_round": None, "pricing_budget_s": None, "in_process": True}]  # the fleet's defaults
    assert "award latency" in out.output and "time to settle per job" in out.output and "value_gap" in out.output
    assert json.loads((tmp_path / "r.json").read_text())["latencies_ms"] == [20.0, 30.0, 45.0]
    assert (tmp_path / "h.png").stat().st_size > 1000


def test_the_sweep_runs_what_fits_and_names_what_it_skips(tmp_path, monkeypatch):
    ran = []
    monkeypatch.setattr(bf, "bench_fleet", lambda n, m, seed, paper=True, in_process=True:
                        ran.append((n, m, in_process)) or _result(n, m))
    out = CliRunner().invoke(app, ["bench-fleet", "--sweep", "--max-work", "1000", "--max-tasks", "200",
                                   "--json", str(tmp_path / "s.json")])
    assert out.exit_code == 0, out.output
    assert ran == [(5, 100, True), (5, 200, True), (10, 100, True)]
    assert "skipping 40 agents x 1000 tasks" in " ".join(out.output.split())
    rows = json.loads((tmp_path / "s.json").read_text())
    assert len(rows) == 16 and sum(1 for r in rows if not r["skipped"]) == 3


def test_the_timing_flags_reach_the_fleet(monkeypatch):
    asked = []
    monkeypatch.setattr(bf, "bench_fleet", lambda n, m, seed, drop, **kw: asked.append(kw) or _result(n, m))
    out = CliRunner().invoke(app, ["bench-fleet", "--awards-per-round", "1", "--pricing-budget", "0"])
    assert out.exit_code == 0, out.output
    assert asked == [{"awards_per_round": 1, "pricing_budget_s": 0.0, "in_process": True}]
    out = CliRunner().invoke(app, ["bench-fleet", "--no-reference"])
    assert out.exit_code == 0, out.output
    assert asked[-1]["in_process"] is False  # the runtime's figures alone (1000 tasks: no 7-minute reference)
    assert CliRunner().invoke(app, ["bench-fleet", "--awards-per-round", "0"]).exit_code == 2
