"""Shortest paths around the shelves: a visibility graph over the inflated obstacles.

For a disc robot among axis-aligned rectangles, growing every rectangle by the robot's
radius turns the robot into a point, and the shortest collision-free path between two
points runs straight or bends only at corners of the grown rectangles.  So the
roadmap's nodes are those corners (pushed out by a hair so a path may graze an edge);
two nodes are linked when the segment between them crosses no rectangle's interior.
This is what bidders price and what the twin drives, so they agree.

Two regimes, chosen by the number of corners:

* up to :data:`EXACT_MAX_CORNERS` (64 shelf units; every shipped layout): the exact graph.
  All-pairs distances between corners are computed once (Floyd-Warshall, vectorised);
  any set of task points then gets its travel-cost matrix from two min-plus products.
  Building is O(corners^2 * boxes + corners^3); memory is bounded by chunking.
* above that (site scale): a sparse visibility graph (:mod:`tendernet.sim2d.sparse`),
  each corner linked to the visible corners near it, searched on demand (Dijkstra with
  early exit, a bounded cache of rows).  Building is about linear in the corners; paths
  may be slightly longer than exact ones (the graph bends where a long straight line
  would do; such lines are tried directly between the points priced).

Geometry (segments against boxes) is :mod:`tendernet.sim2d.geometry`.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from tendernet.sim2d.geometry import CHUNK_ELEMENTS, BoxGrid, inside, segments_blocked, visibility
from tendernet.sim2d.layout import Layout, LayoutError
from tendernet.sim2d.sparse import SparseGraph

__all__ = ["CHUNK_ELEMENTS", "DIRECT_M", "EXACT_MAX_CORNERS", "Roadmap", "segments_blocked"]

_PUSH = 1e-6  # corners sit this far outside the grown rectangle
EXACT_MAX_CORNERS = 256  # above this the sparse graph: Floyd-Warshall over 256 corners takes about a second
ROW_CACHE_ELEMENTS = 1 << 20  # exact regime: cached point-to-corner rows, in floats (8 MiB)
DIRECT_M = 30.0  # sparse regime: straight lines between query points up to this long are tried first


def _min_plus(a: np.ndarray, b: np.ndarray, chunk: int | None = None) -> np.ndarray:
    """(a min-plus b)[i, j] = min_k a[i, k] + b[k, j], in row chunks to bound memory."""
    if chunk is None:
        chunk = max(1, CHUNK_ELEMENTS // max(1, a.shape[1] * b.shape[1]))
    out = np.empty((a.shape[0], b.shape[1]))
    for s in range(0, a.shape[0], chunk):
        out[s : s + chunk] = (a[s : s + chunk, :, None] + b[None, :, :]).min(axis=1)
    return out


def _key(p: np.ndarray) -> tuple[float, float]:
    return (round(float(p[0]), 6), round(float(p[1]), 6))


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
        self.corners = corners[on_floor & ~inside(corners, self.boxes)]
        self.grid = BoxGrid(self.boxes)
        self._rows: OrderedDict[tuple[float, float], np.ndarray] = OrderedDict()
        self.exact = len(self.corners) <= EXACT_MAX_CORNERS
        self.sparse: SparseGraph | None = None
        if self.exact:
            self.corner_dist, self._next = self._all_pairs()
        else:
            self.sparse = SparseGraph(self.corners, self.boxes)

    def _corner_row(self, p: np.ndarray) -> np.ndarray:
        """Straight-line distances from ``p`` to every corner it sees (inf elsewhere); targets come
        back (pick points), so rows are cached, the oldest dropped beyond :data:`ROW_CACHE_ELEMENTS`."""
        key = _key(p)
        row = self._rows.get(key)
        if row is None:
            row = np.hypot(*(self.corners - p).T)
            row[segments_blocked(np.broadcast_to(p, self.corners.shape), self.corners, self.boxes)] = np.inf
            self._rows[key] = row
            if len(self._rows) * max(1, len(self.corners)) > ROW_CACHE_ELEMENTS:
                self._rows.popitem(last=False)
        else:
            self._rows.move_to_end(key)
        return row

    def _all_pairs(self) -> tuple[np.ndarray, np.ndarray]:
        n = len(self.corners)
        dist = visibility(self.corners, self.corners, self.boxes)
        nxt = np.tile(np.arange(n), (n, 1))
        np.fill_diagonal(dist, 0.0)
        for k in range(n):  # Floyd-Warshall, one vectorised relaxation per corner
            via = dist[:, k : k + 1] + dist[k : k + 1, :]
            better = via < dist
            dist = np.where(better, via, dist)
            nxt = np.where(better, nxt[:, k : k + 1], nxt)
        return dist, nxt

    def _check(self, points: np.ndarray) -> None:
        bad = np.flatnonzero(inside(points, self.boxes))
        if bad.size:
            p = points[bad[0]]
            raise LayoutError(f"point ({p[0]:g}, {p[1]:g}) is inside an obstacle of layout {self.layout.name!r} "
                              f"(grown by the robot radius)")

    def _no_path(self, a: np.ndarray, b: np.ndarray) -> LayoutError:
        return LayoutError(f"no path between ({a[0]:g}, {a[1]:g}) and ({b[0]:g}, {b[1]:g}) "
                           f"on layout {self.layout.name!r}")

    def _direct(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Straight-line lengths a[i] -> b[j] where unobstructed and (sparse regime) short enough."""
        if self.exact:
            return visibility(a, b, self.boxes)
        straight = np.sqrt(((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=-1))
        out = np.full(straight.shape, np.inf)
        i, j = np.nonzero(straight <= DIRECT_M)
        seen = ~self.grid.blocked(a[i], b[j])
        out[i[seen], j[seen]] = straight[i[seen], j[seen]]
        return out

    def distances(self, points: np.ndarray) -> np.ndarray:
        """Shortest collision-free path length between every pair of points: (n, n)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        self._check(points)
        direct = self._direct(points, points)
        if len(self.corners) == 0:
            out = direct
        elif self.exact:
            to_corner = visibility(points, self.corners, self.boxes)
            out = np.minimum(direct, _min_plus(_min_plus(to_corner, self.corner_dist), to_corner.T))
        else:
            out = np.minimum(direct, self._sparse_distances(points))
            # long straight lines the graph bends: test those pairs (few; short ones were tested above)
            straight = np.sqrt(((points[:, None, :] - points[None, :, :]) ** 2).sum(axis=-1))
            bent = (straight > DIRECT_M) & (out > straight * (1 + 1e-9)) & np.triu(np.ones_like(out, bool), 1)
            i, j = np.nonzero(bent)
            seen = ~self.grid.blocked(points[i], points[j])
            out[i[seen], j[seen]] = out[j[seen], i[seen]] = straight[i[seen], j[seen]]
        np.fill_diagonal(out, 0.0)
        if np.isinf(out).any():
            i, j = np.argwhere(np.isinf(out))[0]
            raise self._no_path(points[i], points[j])
        return out

    def _sparse_distances(self, points: np.ndarray) -> np.ndarray:
        assert self.sparse is not None
        links = self.sparse.attach(points)
        width = max((len(x) for x in links), default=0)
        idx = np.zeros((len(points), max(width, 1)), dtype=np.intp)
        w = np.full(idx.shape, np.inf)
        for q, lq in enumerate(links):
            for a, (c, d) in enumerate(lq):
                idx[q, a], w[q, a] = c, d
        out = np.full((len(points), len(points)), np.inf)
        have = [p for p in range(len(points)) if links[p]]
        rows = self.sparse.rows([_key(points[p]) for p in have], [links[p] for p in have])
        for p, row in zip(have, rows, strict=True):
            out[p] = (row.astype(np.float64)[idx] + w).min(axis=1)
        return np.minimum(out, out.T)  # symmetric, up to float32 rounding of the cached rows

    def lengths_from(self, a: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Shortest path lengths from one point to each of ``points``: (m,), inf where none."""
        pa = np.asarray(a, dtype=np.float64).reshape(1, 2)
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        direct = self._direct(pa, points)[0]
        if len(self.corners) == 0 or not len(points):
            return direct
        if self.exact:
            via = _min_plus(visibility(pa, self.corners, self.boxes), self.corner_dist)  # (1, corners)
            around = (via + visibility(points, self.corners, self.boxes)).min(axis=1)
            return np.minimum(direct, around)
        assert self.sparse is not None
        return self.sparse.lengths(self.sparse.attach(pa)[0], self.sparse.attach(points), direct)

    def corner_routes(self, a: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
        """Exact regime: (length of the shortest path from ``a`` to each corner, the corner it
        leaves ``a`` by); None in the sparse regime.  One visibility row and one min-plus row."""
        if not self.exact or not len(self.corners):
            return None
        ta = visibility(np.asarray(a, dtype=np.float64).reshape(1, 2), self.corners, self.boxes)[0]
        total = ta[:, None] + self.corner_dist
        first = np.argmin(total, axis=0)
        return total[first, np.arange(len(self.corners))], first

    def corner_path(self, a: np.ndarray, first: int, corner: int) -> np.ndarray:
        """The path from ``a`` leaving by corner ``first`` to ``corner`` (see :meth:`corner_routes`)."""
        chain = [int(first)]
        while chain[-1] != corner:
            chain.append(int(self._next[chain[-1], corner]))
        return np.vstack([np.asarray(a, dtype=np.float64).reshape(1, 2), self.corners[chain]])

    def inside(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which points (m, 2) lie inside an obstacle grown by the radius plus ``margin``."""
        return inside(points, self.boxes + np.array([-margin, -margin, margin, margin]))

    def corners_near(self, p: np.ndarray, radius: float) -> np.ndarray:
        """Roadmap corners within ``radius`` of ``p``: (k, 2)."""
        return self.corners[np.hypot(*(self.corners - np.asarray(p)).T) < radius] if len(self.corners) else self.corners

    def free_point(self, p: tuple[float, float]) -> tuple[float, float]:
        """``p``, or if it lies inside a grown obstacle (a robot pressed against a shelf), the
        nearest point just outside it."""
        x, y = p
        for _ in range(4):  # overlapping boxes: a few pushes settle it
            b = self.boxes
            hit: np.ndarray | list[int] = (
                np.flatnonzero((b[:, 0] < x) & (x < b[:, 2]) & (b[:, 1] < y) & (y < b[:, 3])) if len(b) else [])
            if not len(hit):
                break
            b = b[hit[0]]
            moves = [(b[0] - 2 * _PUSH - x, 0.0), (b[2] + 2 * _PUSH - x, 0.0), (0.0, b[1] - 2 * _PUSH - y),
                     (0.0, b[3] + 2 * _PUSH - y)]
            dx, dy = min(moves, key=lambda m: abs(m[0]) + abs(m[1]))
            x, y = x + dx, y + dy
        return (float(x), float(y))

    def visible_from(self, a: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Which of ``points`` (m, 2) the point ``a`` sees along a straight free line: (m,) bool."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        pa = np.repeat(np.asarray(a, dtype=np.float64).reshape(1, 2), len(points), axis=0)
        return ~(segments_blocked(pa, points, self.boxes) if self.exact else self.grid.blocked(pa, points))

    def _blocked(self, pa: np.ndarray, pb: np.ndarray) -> bool:
        return bool((segments_blocked(pa, pb, self.boxes) if self.exact else self.grid.blocked(pa, pb))[0])

    def path(self, a: tuple[float, float], b: tuple[float, float]) -> np.ndarray:
        """Waypoints (k, 2) of a shortest path from a to b, both ends included."""
        pa, pb = np.array([a], dtype=np.float64), np.array([b], dtype=np.float64)
        self._check(np.vstack([pa, pb]))
        if len(self.corners) == 0 or not self._blocked(pa, pb):
            return np.vstack([pa, pb])
        if self.exact:
            ta, tb = self._corner_row(pa[0]), self._corner_row(pb[0])
            total = ta[:, None] + self.corner_dist + tb[None, :]
            i, j = np.unravel_index(np.argmin(total), total.shape)
            if not np.isfinite(total[i, j]):
                raise self._no_path(pa[0], pb[0])
            chain = [int(i)]
            while chain[-1] != j:
                chain.append(int(self._next[chain[-1], j]))
        else:
            assert self.sparse is not None
            la, lb = self.sparse.attach(np.vstack([pa, pb]))
            found = self.sparse.path(la, lb, pb[0])
            if found is None:
                raise self._no_path(pa[0], pb[0])
            chain = found
        return np.vstack([pa, self.corners[chain], pb])
