"""Distance matrices between points: the travel cost C(t_j) of formula (5) and Dis(a, b) of (8)."""

from __future__ import annotations

from typing import Literal

import numpy as np

Metric = Literal["euclidean", "manhattan"]


def distance_matrix(a: np.ndarray, b: np.ndarray | None = None, metric: Metric = "euclidean") -> np.ndarray:
    """Pairwise distances between the rows of ``a`` (k, 2) and ``b`` (l, 2), shape (k, l).

    ``manhattan`` is formula (5), |x_i - x_j| + |y_i - y_j|; ``euclidean`` is the straight
    line that section 4.2.2's reported totals use.
    """
    a = np.asarray(a, dtype=np.float64).reshape(-1, 2)
    b = a if b is None else np.asarray(b, dtype=np.float64).reshape(-1, 2)
    # one (k, l) array per coordinate, not a (k, l, 2) one summed over its last axis: the same
    # sums in the same order (bit-identical), 5x faster at 221 points (every bidder's pricing)
    dx = a[:, 0, None] - b[None, :, 0]
    dy = a[:, 1, None] - b[None, :, 1]
    if metric == "manhattan":
        return np.abs(dx) + np.abs(dy)
    if metric == "euclidean":
        return np.sqrt(dx * dx + dy * dy)
    raise ValueError(f"unknown metric {metric!r}; expected 'euclidean' or 'manhattan'")
