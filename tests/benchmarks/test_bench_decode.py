"""The decode benchmark runs (briefly), so it does not rot; the figures come from the script."""

from __future__ import annotations

from tests.benchmarks.bench_decode import measure


def test_the_decode_benchmark_runs():
    lines: list[str] = []
    ratios = measure(seconds=0.05, out=lines.append)
    assert len(lines) == 8 and set(ratios) >= {"cfp 10 jobs", "cfp 200 jobs", "cfp 5000 jobs"}
    assert all(r > 0 for r in ratios.values())  # figures are printed by the script, never asserted on time
