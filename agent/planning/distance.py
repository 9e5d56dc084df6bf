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
    a = np.asarray(a, dtype=np.float64)
    b = a if b is None else np.asarray(b, dtype=np.float64)
    diff = a[:, None, :] - b[None, :, :]
    if metric == "manhattan":
        return np.abs(diff).sum(axis=-1)
    if metric == "euclidean":
        return np.sqrt((diff * diff).sum(axis=-1))
    raise ValueError(f"unknown metric {metric!r}; expected 'euclidean' or 'manhattan'")
