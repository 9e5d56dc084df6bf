"""bench-fleet's own output: the text histogram, the sweep's plan and what it skips, the PNGs."""

from __future__ import annotations

import re

import numpy as np

from tendernet.agent.bench.fleet import FleetBench, SweepPoint, sweep_plan, text_histogram


def test_the_text_histogram_counts_every_value_once_and_scales_its_bars():
    xs = np.random.default_rng(0).gamma(3.0, 10.0, 500)
    lines = text_histogram(xs, bins=10, width=30, unit=" ms")
    assert len(lines) == 10
    counts = [int(re.search(r"\s(\d+) #*$", line).group(1)) for line in lines]
    assert sum(counts) == 500
    bars = [line.count("#") for line in lines]
    assert max(bars) == 30 and bars[counts.index(max(counts))] == 30
    assert text_histogram([]) == ["(no values)"]


def test_the_sweep_skips_what_does_not_fit_and_says_why():
    points = sweep_plan(agents=(5, 40, 80), tasks=(100, 1000), max_work=8000, max_agents=40, max_tasks=1000)
    skipped = {(p.robots, p.tasks): p.skipped for p in points}
    assert skipped[(5, 100)] == "" and skipped[(5, 1000)] == "" and skipped[(40, 100)] == ""
    assert "40 x 1000" in skipped[(40, 1000)] and "8000" in skipped[(40, 1000)]
    assert "80 agent processes" in skipped[(80, 100)]
    assert "1000 tasks > 400" in sweep_plan(agents=(5,), tasks=(1000,))[0].skipped


def _result(n: int, m: int) -> FleetBench:
    return FleetBench(n, m, "makespan", 1.0 * m / 50, 1.5 * m / 50, 0.03, 0.05, 25.0, 60.0, 62.0, 31.0, 30.5, 0.016,
                      150.0, 149.0, 31.0, 30.5, m, latencies_ms=[20.0, 30.0, 45.0], settle_times_s=[0.5, 2.0, 3.0])


def test_the_pngs_are_written(tmp_path):
    from tendernet.agent.bench.plots import histograms_png, sweep_png

    assert histograms_png(_result(10, 200), tmp_path / "h.png").stat().st_size > 1000
    points = [SweepPoint(n, m, _result(n, m)) for n in (5, 10) for m in (100, 200)] + [SweepPoint(40, 1000, None, "x")]
    assert sweep_png(points, tmp_path / "s.png").stat().st_size > 1000
