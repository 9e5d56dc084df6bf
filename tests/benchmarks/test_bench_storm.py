"""The storm benchmark runs (briefly, with real processes), so it does not rot; figures come from the script."""

from __future__ import annotations

import pytest

from tests.benchmarks.bench_storm import main


@pytest.mark.slow
def test_the_storm_benchmark_runs_and_the_real_order_allocates():
    lines: list[str] = []
    figures = main(rate=100.0, seconds=2.0, n_jobs=50, out=lines.append)
    assert len(lines) == 5 and figures["during_s"] > 0  # allocate() checked every job is held once
