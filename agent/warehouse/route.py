"""The internal route of one pick-by-order job: visit every pick point once, end at a drop-off station.

A shortest Hamiltonian path with a free start (the planner prices the approach to the
first pick, formula (8)) and the end one of the picking stations.  Up to
:data:`EXACT_MAX` points it is exact: Held-Karp dynamic programming over subsets,
vectorised one subset size at a time (15 points, the paper's largest order: 2^15 x 15
states, a few tens of milliseconds).  Larger jobs (a user's big order) get nearest
neighbour built back from each end and then 2-opt, which is not exact.

Pure: a travel-cost matrix and indices in, an order out.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import pairwise

import numpy as np

EXACT_MAX = 15


def route_length(dist: np.ndarray, seq: Sequence[int], end: int) -> float:
    """Length of visiting ``seq`` (rows of ``dist``) in order and then ``end``."""
    return float(sum(dist[a, b] for a, b in pairwise(seq)) + dist[seq[-1], end])


def _held_karp(d: np.ndarray, e: np.ndarray) -> tuple[list[int], int, float]:
    """Exact: d (n, n) between the points, e (n, m) from each point to each end; local indices out."""
    n = len(d)
    full = (1 << n) - 1
    dp = np.full((1 << n, n), np.inf)
    parent = np.full((1 << n, n), -1, dtype=np.int8)
    bits = 1 << np.arange(n)
    dp[bits, np.arange(n)] = 0.0
    masks = np.arange(1 << n)
    popcount = np.zeros(1 << n, dtype=np.int8)
    for k in range(n):
        popcount += (masks >> k) & 1
    for size in range(2, n + 1):
        targets = masks[popcount == size]  # (T,)
        prev = targets[:, None] ^ bits[None, :]  # (T, k): the target without its last point k
        has_k = (targets[:, None] & bits[None, :]) != 0
        cand = dp[prev] + d.T[None, :, :]  # [t, k, j] = dp[prev_tk, j] + d[j, k]
        best = cand.min(axis=2)
        arg = cand.argmin(axis=2)
        best[~has_k] = np.inf
        dp[targets] = best
        parent[targets] = arg
    total = dp[full][:, None] + e  # (n, m)
    first, end = np.unravel_index(int(np.argmin(total)), total.shape)
    length = float(total[first, end])
    j = int(first)
    seq, mask = [j], full
    while mask & (mask - 1):  # more than one point left
        pj = int(parent[mask, j])
        mask ^= 1 << j
        j = pj
        seq.append(j)
    return seq[::-1], int(end), length


def _two_opt(d: np.ndarray, e: np.ndarray, end: int) -> tuple[list[int], float]:
    """Nearest neighbour from the end backwards, then 2-opt with the end fixed."""
    n = len(d)
    left = set(range(n))
    cur = int(np.argmin(e[:, end]))
    back = [cur]
    left.discard(cur)
    while left:
        cur = min(left, key=lambda k: d[k, back[-1]])
        back.append(cur)
        left.discard(cur)
    seq = back[::-1]
    ext = np.vstack([np.hstack([d, e[:, end : end + 1]]), np.full(n + 1, np.inf)])  # node n = the end

    def length(s: list[int]) -> float:
        return float(sum(ext[a, b] for a, b in pairwise(s)) + ext[s[-1], n])

    best = length(seq)
    improved = True
    while improved:
        improved = False
        for i in range(n - 1):
            for k in range(i + 1, n):
                cand = seq[:i] + seq[i : k + 1][::-1] + seq[k + 1 :]
                c = length(cand)
                if c < best - 1e-9:
                    seq, best, improved = cand, c, True
    return seq, best


def best_route(dist: np.ndarray, picks: Sequence[int], ends: Sequence[int]) -> tuple[list[int], int, float]:
    """Visit ``picks`` (rows of ``dist``) once each and end at one of ``ends``: (order, end, length).

    The order lists the picks as rows of ``dist``; the length counts from the first pick
    to the end (the approach to the first pick is not part of the job).
    """
    picks, ends = list(picks), list(ends)
    if not picks or not ends:
        raise ValueError("a route needs at least one pick and one end")
    d = dist[np.ix_(picks, picks)]
    e = dist[np.ix_(picks, ends)]
    if len(picks) <= EXACT_MAX:
        seq, end, length = _held_karp(d, e)
    else:
        tries = [(_two_opt(d, e, m), m) for m in range(len(ends))]
        (seq, length), end = min(tries, key=lambda t: t[0][1])
    return [picks[k] for k in seq], ends[end], length
