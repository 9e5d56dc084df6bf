"""Segments against axis-aligned boxes: the one geometric test the roadmap is built from.

:func:`segments_blocked` tests every segment against every box (Liang-Barsky, vectorised);
:class:`BoxGrid` does the same for many short segments among many boxes by testing each
spatially sorted group of segments only against the boxes that overlap the group's
bounding box, so a site of thousands of shelves costs what its neighbourhoods cost.
"""

from __future__ import annotations

import numpy as np

SHRINK = 1e-7  # a segment touching a rectangle's boundary does not cross it
CHUNK_ELEMENTS = 1 << 20  # float64 temporaries per chunk (8 MiB each; the segment test keeps about six)
_GROUP = 256  # segments tested together against the boxes near them


def segments_blocked(p: np.ndarray, q: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """For segments p[i] -> q[i] (S, 2): does each cross the interior of any box (R, 4)? (S,) bool.

    The slab test (Liang-Barsky) of every segment against every box at once.  A segment
    parallel to an axis gets infinite slab parameters (0 * inf = nan where it runs exactly
    along a shrunk edge, which compares false: not blocked, as it should be).
    """
    if boxes.size == 0 or p.size == 0:
        return np.zeros(len(p), dtype=bool)
    b = boxes + np.array([SHRINK, SHRINK, -SHRINK, -SHRINK])
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        inv = 1.0 / (q - p)  # (S, 2)
        t0 = np.zeros((len(p), len(b)))
        t1 = np.ones((len(p), len(b)))
        for axis in (0, 1):
            ta = (b[None, :, axis] - p[:, axis : axis + 1]) * inv[:, axis : axis + 1]
            tb = (b[None, :, axis + 2] - p[:, axis : axis + 1]) * inv[:, axis : axis + 1]
            t0 = np.fmax(t0, np.minimum(ta, tb))  # fmax/fmin: a nan slab leaves the interval as it is ...
            t1 = np.fmin(t1, np.maximum(ta, tb))
            along = np.isnan(ta) | np.isnan(tb)  # ... but a segment along a shrunk edge never enters
            t1[along] = -1.0
        return np.any(t0 < t1, axis=1)


def inside(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Which points (m, 2) lie strictly inside any box (R, 4): (m,) bool, in chunks."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if boxes.size == 0 or not len(points):
        return np.zeros(len(points), dtype=bool)
    out = np.empty(len(points), dtype=bool)
    rows = max(1, CHUNK_ELEMENTS // len(boxes))
    for s in range(0, len(points), rows):
        x, y = points[s : s + rows, None, 0], points[s : s + rows, None, 1]
        out[s : s + rows] = np.any((x > boxes[:, 0]) & (x < boxes[:, 2]) & (y > boxes[:, 1]) & (y < boxes[:, 3]),
                                   axis=1)
    return out


def visibility(a: np.ndarray, b: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Straight-line distance a[i] -> b[j] where unobstructed, inf elsewhere: (len(a), len(b)).

    Rows of ``a`` go in chunks so that no temporary exceeds :data:`CHUNK_ELEMENTS` (segments x boxes).
    """
    dist = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))
    rows = max(1, CHUNK_ELEMENTS // max(1, len(b) * max(1, len(boxes))))
    for s in range(0, len(a), rows):
        chunk = a[s : s + rows]
        ia, ib = np.meshgrid(np.arange(len(chunk)), np.arange(len(b)), indexing="ij")
        blocked = segments_blocked(chunk[ia.ravel()], b[ib.ravel()], boxes).reshape(ia.shape)
        dist[s : s + rows][blocked] = np.inf
    return dist


class BoxGrid:
    """Many segments against many boxes, each group of nearby segments against the boxes near it."""

    def __init__(self, boxes: np.ndarray) -> None:
        self.boxes = np.asarray(boxes, dtype=np.float64).reshape(-1, 4)

    def blocked(self, p: np.ndarray, q: np.ndarray) -> np.ndarray:
        """For segments p[i] -> q[i]: does each cross a box's interior? (S,) bool."""
        p, q = np.asarray(p, dtype=np.float64).reshape(-1, 2), np.asarray(q, dtype=np.float64).reshape(-1, 2)
        out = np.zeros(len(p), dtype=bool)
        if not len(p) or not len(self.boxes):
            return out
        mid = (p + q) / 2
        cell = max(float(np.median(np.hypot(*(q - p).T))) * 2.0, 1e-3)
        order = np.lexsort((np.floor(mid[:, 0] / cell), np.floor(mid[:, 1] / cell)))  # spatially sorted
        b = self.boxes
        for s in range(0, len(order), _GROUP):
            idx = order[s : s + _GROUP]
            lo = np.minimum(p[idx], q[idx]).min(axis=0)
            hi = np.maximum(p[idx], q[idx]).max(axis=0)
            near = b[(b[:, 0] < hi[0]) & (b[:, 2] > lo[0]) & (b[:, 1] < hi[1]) & (b[:, 3] > lo[1])]
            if not len(near):
                continue
            rows = max(1, CHUNK_ELEMENTS // len(near))
            for c in range(0, len(idx), rows):
                sub = idx[c : c + rows]
                out[sub] = segments_blocked(p[sub], q[sub], near)
        return out
