"""Bidder pre-selection by capability, formula (4): robot i may bid for task j iff b_iz >= q_jz for all z."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np


def capability_matrix(
    robot_caps: list[dict[str, float]], task_reqs: list[dict[str, float]]
) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Dense capability vectors b (n, k) and requirement vectors q (m, k) over the union of names.

    A name a robot does not list counts as 0, as the paper defines.
    """
    names = sorted({k for c in robot_caps for k in c} | {k for q in task_reqs for k in q})
    b = np.array([[c.get(k, 0.0) for k in names] for c in robot_caps], dtype=np.float64)
    q = np.array([[r.get(k, 0.0) for k in names] for r in task_reqs], dtype=np.float64)
    return b.reshape(len(robot_caps), len(names)), q.reshape(len(task_reqs), len(names)), names


def capable_one(capabilities: Mapping[str, float], requires: Mapping[str, float]) -> bool:
    """Formula (4) for one robot and one task: b_z >= q_z for every required z (missing b_z = 0).

    The scalar twin of :func:`capable`, for the runtime's roles, which see one robot's
    announced capabilities and one job's requirements at a time.
    """
    return all(capabilities.get(k, 0.0) >= v for k, v in requires.items())


def capable(b: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Formula (4): boolean (n, m), True where robot i meets every requirement of task j."""
    return np.all(b[:, None, :] >= q[None, :, :], axis=-1)


def eligible_bidders(capable_mask: np.ndarray, task: int) -> np.ndarray:
    """Indices of the robots a call for bids on ``task`` goes to (section 3.1, step 1)."""
    return np.flatnonzero(capable_mask[:, task])
