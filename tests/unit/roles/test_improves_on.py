"""improves_on: whether a searched plan is worth its transfers, under each objective, by > min_gain.

Two robots (nodes 0, 1), two jobs (nodes 2, 3), a hand-made distance matrix: each plan
below gives each robot one job, so a plan's legs are exactly the matrix entries chosen.
Speeds 1, no service time: under "makespan" a robot's completion time is its leg.
"""

from __future__ import annotations

import numpy as np
import pytest

from tendernet.agent.roles.improve import TransferSearch, improves_on, transfers_of

KEEP = [[2], [3]]  # robot 0 does job 2, robot 1 job 3: the plan as it stands
SWAP = [[3], [2]]  # the other way round
ONE = [[2, 3], []]  # robot 0 does both


def search(objective: str, legs: dict[tuple[int, int], float], current=KEEP, min_gain: float = 1e-3,
           ) -> TransferSearch:
    dist = np.zeros((4, 4))
    for (i, j), d in legs.items():
        dist[i, j] = dist[j, i] = d
    extra = {}
    if objective == "makespan":
        extra = dict(speed=np.ones(2), service=np.zeros(2), offset=np.zeros(2))
    return TransferSearch(objective, dist, [0, 1], [list(c) for c in current], np.ones((2, 2), dtype=bool), 2,
                          ["a", "b"], ["j2", "j3"], 0.0, min_gain, None, **extra)


def legs(keep: tuple[float, float], swap: tuple[float, float], between: float = 1.0) -> dict[tuple[int, int], float]:
    """KEEP's legs (0->2, 1->3) and SWAP's (0->3, 1->2)."""
    return {(0, 2): keep[0], (1, 3): keep[1], (0, 3): swap[0], (1, 2): swap[1], (2, 3): between}


# KEEP: completion times (10, 5): makespan 10, total 15
WORSE = legs((10, 5), (12, 8))  # SWAP: makespan 12, total 20
EQUAL = legs((10, 5), (5, 10))  # SWAP: makespan 10, total 15
BETTER = legs((10, 5), (6, 4))  # SWAP: makespan 6, total 10


@pytest.mark.parametrize("objective", ["makespan", "distance"])
@pytest.mark.parametrize("case, expected", [(WORSE, False), (EQUAL, False), (BETTER, True)],
                         ids=["worse", "equal", "better"])
def test_a_plan_improves_only_when_it_is_better(objective, case, expected):
    s = search(objective, case)
    assert improves_on(s, SWAP) is expected
    assert improves_on(s, KEEP) is False  # the plan as it stands never improves on itself
    assert bool(transfers_of(s, SWAP)) is expected


def test_makespan_judges_by_the_latest_completion_distance_by_the_total():
    # KEEP (10, 5): makespan 10, total 15; SWAP (7, 9): makespan 9, total 16
    s = legs((10, 5), (7, 9))
    assert improves_on(search("makespan", s), SWAP)  # a shorter makespan, though a longer total
    assert not improves_on(search("distance", s), SWAP)
    # KEEP (6, 6): makespan 6, total 12; SWAP (8, 1): makespan 8, total 9
    s = legs((6, 6), (8, 1))
    assert not improves_on(search("makespan", s), SWAP)  # a longer makespan, though a shorter total
    assert improves_on(search("distance", s), SWAP)


def test_at_an_equal_makespan_the_shorter_total_improves():
    between = {(0, 2): 10, (2, 3): 1, (1, 3): 11}
    # KEEP (10, 11): makespan 11, total 21; ONE (10 + 1, 0): makespan 11, total 11
    assert improves_on(search("makespan", between, current=KEEP), ONE)
    assert not improves_on(search("makespan", between, current=ONE), KEEP)


# --- min_gain: an improvement smaller than it is not worth the transfers ---------------------------

# KEEP (10, 5): makespan 10, total 15; SWAP (9.8, 5): makespan 9.8 (2 % better), total 14.8 (1.3 % better)
SLIGHTLY = legs((10, 5), (9.8, 5))


@pytest.mark.parametrize("objective", ["makespan", "distance"])
def test_a_gain_below_min_gain_is_no_improvement(objective):
    assert not improves_on(search(objective, SLIGHTLY, min_gain=0.05), SWAP)
    assert transfers_of(search(objective, SLIGHTLY, min_gain=0.05), SWAP) == []
    assert improves_on(search(objective, SLIGHTLY, min_gain=0.01), SWAP)  # the same plans, a smaller bar
    assert transfers_of(search(objective, SLIGHTLY, min_gain=0.01), SWAP) == [("j3", "b", "a"), ("j2", "a", "b")]


def test_under_makespan_min_gain_bars_the_tie_break_on_the_total_too():
    # KEEP (10, 5): makespan 10, total 15; SWAP (10, 4.9): makespan 10, total 14.9 (0.7 % shorter)
    s = legs((10, 5), (10, 4.9))
    assert not improves_on(search("makespan", s, min_gain=0.05), SWAP)
    assert improves_on(search("makespan", s, min_gain=0.001), SWAP)
