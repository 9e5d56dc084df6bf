"""Issue 8's chaos scenarios as tests: real agent processes, the independent observer.

CI runs the scenarios that declare it (``Scenario.ci`` in agent/chaos/scenarios.py; each
of the others says why it is left to the campaign), nothing listed here.  Those that hold
today are plain tests and must keep holding.  Those the issue reports broken (``known``)
are strict xfails naming the missing mechanism: each fails today (which is the point: the
failing-first test of its fix), and the day the mechanism makes it pass, strict turns the
XPASS into a failure so the marker is removed.  A failing-today scenario is tried on three
seeds, stopping at the first violation, so a lucky pass on one seed does not flip it.
Partition scenarios need root and ``ip`` (one network namespace per robot host); without
them they are skipped with the reason.  Failing runs are kept under
``$TENDERNET_CHAOS_KEEP`` (default: pytest's tmp_path) with their replay command.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tendernet.agent.chaos.campaign import Windows, run_one
from tendernet.agent.chaos.netns import unavailable
from tendernet.agent.chaos.scenarios import SCENARIOS, by_name

pytestmark = [pytest.mark.slow, pytest.mark.timeout(300)]

ROBOTS, TASKS = 5, 24
# CI's windows: a fixed mechanism must converge within 12 s of the last fault (the issue's
# target is p99 < 6 s), held for 3 s without a break, watched at least 5 s.  A phase (an
# order allocated, settled) may take 40 s: with 30 % of every message dropped, 5 x 24
# allocates in a median 22 s (docs/chaos.md), so the 25 s this had was a coin
# toss (it stalled at 26 s in a CI run with every job held once); a stall is "never", not
# "slower than the median".
CI = Windows(phase_s=40.0, settle_min_s=5.0, stable_s=3.0, converge_s=12.0)

# Which scenarios CI runs is declared on each (Scenario.ci; why not, in why_not_ci, with what
# was measured): the ones that hold are plain tests, the ones known to fail today (``known``)
# strict xfails.  `tendernet chaos all` runs every one, CI's or not.
HOLDS = [s.name for s in SCENARIOS if s.ci and not s.known]
FAILS_TODAY = [s.name for s in SCENARIOS if s.ci and s.known]  # strict xfails: reported broken, not yet fixed


def _keep(tmp_path: Path) -> Path:
    return Path(os.environ.get("TENDERNET_CHAOS_KEEP", tmp_path))


def _run(name: str, seed: int, tmp_path: Path):
    sc = by_name(name)
    if sc.netns and (reason := unavailable()):
        pytest.skip(reason)
    res = run_one(sc, seed, ROBOTS, TASKS, keep=_keep(tmp_path), windows=CI)
    detail = "\n".join([f"{name} seed {seed}: {res.verdict}; violations {res.violations}",
                        *res.examples, *res.timeline, f"replay: {res.replay}", f"kept: {res.kept}"])
    return res, detail


@pytest.mark.parametrize("name", HOLDS)
def test_holds(name, tmp_path):
    res, detail = _run(name, 1, tmp_path)
    assert res.ok, detail
    if by_name(name).faults and name != "fleet-restart":
        assert res.recovery_s is not None, detail


def _failing_today(name: str):
    return pytest.param(name, marks=pytest.mark.xfail(strict=True, reason=f"issue 8: {by_name(name).known} "
                                                                          "not built yet"))


@pytest.mark.skipif(not FAILS_TODAY, reason="no scenario is known to fail today")
@pytest.mark.parametrize("name", [_failing_today(n) for n in FAILS_TODAY] or ["(none)"])
def test_fails_today(name, tmp_path):
    for seed in (1, 2, 3):
        res, detail = _run(name, seed, tmp_path)
        assert res.ok, detail
