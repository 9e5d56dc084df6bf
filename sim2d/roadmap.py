"""Shortest paths around the shelves: a visibility graph over the inflated obstacles.

For a disc robot among axis-aligned rectangles, growing every rectangle by the robot's
radius turns the robot into a point, and the shortest collision-free path between two
points runs straight or bends only at corners of the grown rectangles.  So the
roadmap's nodes are those corners (pushed out by a hair so a path may graze an edge);
two nodes are linked when the segment between them crosses no rectangle's interior.
All-pairs distances between corners are computed once (Floyd-Warshall, vectorised);
any set of task points then gets its travel-cost matrix from two min-plus products.
This is what bidders price and what the twin drives, so they agree.

Memory is bounded whatever the sizes: the segment test and the min-plus products run in
chunks of at most :data:`CHUNK_ELEMENTS` temporaries (a visibility test of every corner
pair against every box at once asked 954 GiB of a 2000-obstacle layout).  Time is not:
building is O(corners^2 * boxes + corners^3), which is why layouts are limited to
``layout.MAX_OBSTACLES`` obstacles.
"""

from __future__ import annotations

import numpy as np

from tendernet.sim2d.layout import Layout, LayoutError

_PUSH = 1e-6  # corners sit this far outside the grown rectangle
_SHRINK = 1e-7  # a segment touching a rectangle's boundary does not cross it
CHUNK_ELEMENTS = 1 << 20  # float64 temporaries per chunk (8 MiB each; the segment test keeps about six)


def segments_blocked(p: np.ndarray, q: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """For segments p[i] -> q[i] (S, 2): does each cross the interior of any box (R, 4)? (S,) bool.

    Liang-Barsky clipping of every segment against every box at once.
    """
    if boxes.size == 0 or p.size == 0:
        return np.zeros(len(p), dtype=bool)
    b = boxes + np.array([_SHRINK, _SHRINK, -_SHRINK, -_SHRINK])
    d = (q - p)[:, None, :]  # (S, 1, 2)
    p = p[:, None, :]
    t0 = np.zeros((d.shape[0], len(b)))
    t1 = np.ones_like(t0)
    outside = np.zeros_like(t0, dtype=bool)
    for axis in (0, 1):
        lo, hi = b[None, :, axis], b[None, :, axis + 2]
        for pk, qk in ((-d[..., axis], p[..., axis] - lo), (d[..., axis], hi - p[..., axis])):
            parallel = np.abs(pk) < 1e-15
            outside |= parallel & (qk < 0)
            with np.errstate(divide="ignore", invalid="ignore"):
                t = np.where(parallel, 0.0, qk / np.where(parallel, 1.0, pk))
            t0 = np.where(~parallel & (pk < 0), np.maximum(t0, t), t0)
            t1 = np.where(~parallel & (pk > 0), np.minimum(t1, t), t1)
    return np.any(~outside & (t0 < t1), axis=1)


def _inside(points: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    if boxes.size == 0:
        return np.zeros(len(points), dtype=bool)
    x, y = points[:, None, 0], points[:, None, 1]
    return np.any((x > boxes[:, 0]) & (x < boxes[:, 2]) & (y > boxes[:, 1]) & (y < boxes[:, 3]), axis=1)


def _visibility(a: np.ndarray, b: np.ndarray, boxes: np.ndarray) -> np.ndarray:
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


def _min_plus(a: np.ndarray, b: np.ndarray, chunk: int | None = None) -> np.ndarray:
    """(a min-plus b)[i, j] = min_k a[i, k] + b[k, j], in row chunks to bound memory."""
    if chunk is None:
        chunk = max(1, CHUNK_ELEMENTS // max(1, a.shape[1] * b.shape[1]))
    out = np.empty((a.shape[0], b.shape[1]))
    for s in range(0, a.shape[0], chunk):
        out[s : s + chunk] = (a[s : s + chunk, :, None] + b[None, :, :]).min(axis=1)
    return out


class Roadmap:
    """Collision-free shortest paths for a disc robot on a layout."""

    def __init__(self, layout: Layout, radius: float | None = None) -> None:
        self.layout = layout
        self.boxes = layout.boxes(radius)
        grown = self.boxes + np.array([-_PUSH, -_PUSH, _PUSH, _PUSH])
        corners = np.concatenate([grown[:, [0, 1]], grown[:, [2, 1]], grown[:, [2, 3]], grown[:, [0, 3]]]) \
            if len(grown) else np.zeros((0, 2))
        ox, oy = layout.origin
        w, h = layout.size
        on_floor = (corners[:, 0] >= ox) & (corners[:, 0] <= ox + w) & (corners[:, 1] >= oy) & (corners[:, 1] <= oy + h)
        self.corners = corners[on_floor & ~_inside(corners, self.boxes)]
        n = len(self.corners)
        dist = _visibility(self.corners, self.corners, self.boxes)
        nxt = np.tile(np.arange(n), (n, 1))
        np.fill_diagonal(dist, 0.0)
        for k in range(n):  # Floyd-Warshall, one vectorised relaxation per corner
            via = dist[:, k : k + 1] + dist[k : k + 1, :]
            better = via < dist
            dist = np.where(better, via, dist)
            nxt = np.where(better, nxt[:, k : k + 1], nxt)
        self.corner_dist, self._next = dist, nxt

    def _check(self, points: np.ndarray) -> None:
        bad = np.flatnonzero(_inside(points, self.boxes))
        if bad.size:
            p = points[bad[0]]
            raise LayoutError(f"point ({p[0]:g}, {p[1]:g}) is inside an obstacle of layout {self.layout.name!r} "
                              f"(grown by the robot radius)")

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Shortest collision-free path length between every pair of points: (n, n)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        self._check(points)
        direct = _visibility(points, points, self.boxes)
        if len(self.corners) == 0:
            return direct
        to_corner = _visibility(points, self.corners, self.boxes)
        around = _min_plus(_min_plus(to_corner, self.corner_dist), to_corner.T)
        out = np.minimum(direct, around)
        np.fill_diagonal(out, 0.0)
        if np.isinf(out).any():
            i, j = np.argwhere(np.isinf(out))[0]
            raise LayoutError(f"no path between ({points[i][0]:g}, {points[i][1]:g}) and "
                              f"({points[j][0]:g}, {points[j][1]:g}) on layout {self.layout.name!r}")
        return out

    def free_point(self, p: tuple[float, float]) -> tuple[float, float]:
        """``p``, or if it lies inside a grown obstacle (a robot pressed against a shelf), the
        nearest point just outside it."""
        x, y = p
        for _ in range(4):  # overlapping boxes: a few pushes settle it
            hit = [b for b in self.boxes if b[0] < x < b[2] and b[1] < y < b[3]]
            if not hit:
                break
            b = hit[0]
            moves = [(b[0] - 2 * _PUSH - x, 0.0), (b[2] + 2 * _PUSH - x, 0.0), (0.0, b[1] - 2 * _PUSH - y),
                     (0.0, b[3] + 2 * _PUSH - y)]
            dx, dy = min(moves, key=lambda m: abs(m[0]) + abs(m[1]))
            x, y = x + dx, y + dy
        return (float(x), float(y))

    def path(self, a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
        """Waypoints (k, 2) of a shortest path from a to b, both ends included."""
        pa, pb = np.array([a], dtype=np.float64), np.array([b], dtype=np.float64)
        self._check(np.vstack([pa, pb]))
        if np.isfinite(_visibility(pa, pb, self.boxes)[0, 0]) or len(self.corners) == 0:
            return np.vstack([pa, pb])
        ta = _visibility(pa, self.corners, self.boxes)[0]
        tb = _visibility(pb, self.corners, self.boxes)[0]
        total = ta[:, None] + self.corner_dist + tb[None, :]
        i, j = np.unravel_index(np.argmin(total), total.shape)
        if not np.isfinite(total[i, j]):
            raise LayoutError(f"no path between {a} and {b} on layout {self.layout.name!r}")
        chain = [int(i)]
        while chain[-1] != j:
            chain.append(int(self._next[chain[-1], j]))
        return np.vstack([pa, self.corners[chain], pb])
