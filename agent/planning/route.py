"""Open-path route cost (8), cheapest insertion and completion time, on a node-indexed distance matrix.

Nodes are indices into ``dist``; a route is an int array of task nodes visited in order
from a start node (the robot's position, or the task it is executing).  Robots do not
return: the path is open.
"""

from __future__ import annotations

from typing import overload

import numpy as np

ArrayOrFloat = float | np.ndarray


def route_cost(dist: np.ndarray, start: int, order: np.ndarray | list[int]) -> float:
    """Formula (8): C(i, S) = Dis(i, t_1) + sum_k Dis(t_{k-1}, t_k); 0 for an empty list."""
    order = np.asarray(order, dtype=np.intp)
    if order.size == 0:
        return 0.0
    return float(dist[start, order[0]] + dist[order[:-1], order[1:]].sum())


def insertion_deltas(dist: np.ndarray, start: int, order: np.ndarray, tasks: np.ndarray) -> np.ndarray:
    """Extra cost of inserting each of ``tasks`` at each position of ``order``: shape (T, L+1).

    Position p puts the task before ``order[p]``; position L appends it.  Appending costs
    Dis(last, t) only, because the path is open.
    """
    order = np.asarray(order, dtype=np.intp)
    tasks = np.asarray(tasks, dtype=np.intp)
    prev = np.concatenate(([start], order))  # node before each position
    deltas = dist[prev[None, :], tasks[:, None]]  # Dis(prev, t), (T, L+1)
    if order.size:
        nxt = order
        deltas[:, :-1] += dist[tasks[:, None], nxt[None, :]] - dist[prev[:-1], nxt][None, :]
    return deltas


def cheapest_insertion(
    dist: np.ndarray, start: int, order: np.ndarray, tasks: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Best position and its extra cost for each task: (positions (T,), deltas (T,))."""
    deltas = insertion_deltas(dist, start, order, tasks)
    pos = np.argmin(deltas, axis=1)
    return pos, deltas[np.arange(len(pos)), pos]


@overload
def completion_time(cost: float, speed: float, dwell: float) -> float: ...
@overload
def completion_time(cost: np.ndarray, speed: ArrayOrFloat, dwell: ArrayOrFloat) -> np.ndarray: ...
@overload
def completion_time(cost: ArrayOrFloat, speed: ArrayOrFloat, dwell: ArrayOrFloat) -> ArrayOrFloat: ...
def completion_time(cost: ArrayOrFloat, speed: ArrayOrFloat, dwell: ArrayOrFloat) -> ArrayOrFloat:
    """Time to drive a route of cost (8) ``cost`` at ``speed`` and dwell ``dwell`` seconds at its tasks.

    The completion time D(r_i, S_i) of the makespan increment (16); with equal unit speeds
    and no dwell it is the distance, as in the paper.  Broadcasts over arrays.
    """
    return cost / speed + dwell


def insert_at(order: np.ndarray, pos: int, task: int) -> np.ndarray:
    order = np.asarray(order, dtype=np.intp)
    return np.concatenate((order[:pos], np.array([task], dtype=np.intp), order[pos:]))


def insert_each(order: np.ndarray, pos: np.ndarray, tasks: np.ndarray) -> np.ndarray:
    """(T, len(order) + 1): row r is ``insert_at(order, pos[r], tasks[r])``, in one array
    operation (a bidder prices every pooled task this way each round: the loop of
    ``insert_at`` was a tenth of its pricing at 200 tasks)."""
    order = np.asarray(order, dtype=np.intp)
    tasks = np.asarray(tasks, dtype=np.intp)
    if order.size == 0:
        return tasks[:, None].copy()
    j = np.arange(order.size + 1)[None, :]
    p = np.asarray(pos, dtype=np.intp)[:, None]
    out = order[np.clip(np.where(j < p, j, j - 1), 0, order.size - 1)]
    return np.where(j == p, tasks[:, None], out)
