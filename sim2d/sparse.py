"""A sparse visibility graph for site-scale layouts: shortest paths on demand, not all pairs.

The exact roadmap (``roadmap.py``) links every pair of mutually visible corners and keeps
the all-pairs table: O(corners^2 * boxes + corners^3) to build, hopeless at thousands of
shelves.  Here each corner is linked only to visible corners near it: the
:data:`NEAREST` nearest visible ones among its :data:`CANDIDATES` nearest, and the nearest
visible one in each of :data:`SECTORS` directions (a Yao graph, which keeps detours short
and the graph connected where the floor is).  Along an aisle the corners are collinear,
so paths that follow aisles are exact; a path across open floor may bend at extra corners
and be slightly longer than the exact one (measured in ``layout.py``'s docstring).

Queries run Dijkstra over the corners on demand: from a point attached to its visible
corners, stopping once every target is settled.  A source point's full row of corner
distances is cached (an LRU of :data:`CACHE_ROWS` rows, float32), so pricing the same
task points again (bidders do) costs one min per target.
"""

from __future__ import annotations

import heapq
from collections import OrderedDict

import numpy as np

from tendernet.sim2d.geometry import CHUNK_ELEMENTS, BoxGrid

CANDIDATES = 32  # nearest corners tested for visibility from each corner or point
NEAREST = 10  # visible ones kept outright
SECTORS = 8  # plus the nearest visible one in each 45-degree sector
CACHE_ROWS = 256  # cached source rows (each corners x 4 bytes)
_FALLBACK = 512  # candidates tried for a point none of whose nearest corners it sees


def _brute_nearest(points: np.ndarray, corners: np.ndarray, k: int, self_index: np.ndarray | None) -> np.ndarray:
    out = np.empty((len(points), k), dtype=np.intp)
    rows = max(1, CHUNK_ELEMENTS // len(corners))
    for s in range(0, len(points), rows):
        d = ((points[s : s + rows, None, :] - corners[None]) ** 2).sum(axis=-1)
        if self_index is not None:
            d[np.arange(len(d)), self_index[s : s + rows]] = np.inf
        part = np.argpartition(d, k - 1, axis=1)[:, :k]
        order = np.take_along_axis(d, part, axis=1).argsort(axis=1)
        out[s : s + rows] = np.take_along_axis(part, order, axis=1)
    return out


def _nearest(points: np.ndarray, corners: np.ndarray, k: int, exclude_self: bool = False) -> np.ndarray:
    """Indices (m, k) of the k nearest corners of each point.

    Corners are bucketed in square cells holding about 2k each; a point's candidates are the
    corners of its cell and the eight around it, exact unless the k-th nearest lies beyond
    the neighbourhood; points with too few candidates there are searched by brute force
    (chunked: bounded memory).
    """
    k = min(k, len(corners) - (1 if exclude_self else 0))
    if k <= 0:
        return np.empty((len(points), 0), dtype=np.intp)
    self_index = np.arange(len(points)) if exclude_self else None
    lo = corners.min(axis=0)
    span = np.maximum(corners.max(axis=0) - lo, 1e-9)
    cell = float(np.sqrt(span[0] * span[1] * 2 * k / len(corners))) or 1.0
    if len(corners) <= 4 * k or cell <= 0:
        return _brute_nearest(points, corners, k, self_index)
    cc = np.floor((corners - lo) / cell).astype(np.int64)
    pc = np.floor((points - lo) / cell).astype(np.int64)
    width = int(cc[:, 0].max()) + 3
    ckey = (cc[:, 1] + 1) * width + (cc[:, 0] + 1)
    order = np.argsort(ckey, kind="stable")
    sorted_keys = ckey[order]
    out = np.full((len(points), k), -1, dtype=np.intp)
    pkey = (pc[:, 1] + 1) * width + (pc[:, 0] + 1)
    todo: list[int] = []
    for key in np.unique(pkey).tolist():
        mine = np.flatnonzero(pkey == key)
        neigh = [key + dy * width + dx for dy in (-1, 0, 1) for dx in (-1, 0, 1)]
        spans = [order[np.searchsorted(sorted_keys, q) : np.searchsorted(sorted_keys, q, side="right")] for q in neigh]
        cand = np.concatenate(spans)
        if len(cand) < k + 1:
            todo.extend(mine.tolist())
            continue
        d = ((points[mine, None, :] - corners[cand][None]) ** 2).sum(axis=-1)
        if exclude_self:
            d[cand[None, :] == mine[:, None]] = np.inf
        part = np.argpartition(d, k - 1, axis=1)[:, :k]
        srt = np.take_along_axis(d, part, axis=1).argsort(axis=1)
        out[mine] = cand[np.take_along_axis(part, srt, axis=1)]
    if todo:
        idx = np.array(todo)
        out[idx] = _brute_nearest(points[idx], corners, k, None if self_index is None else self_index[idx])
    return out


def _keep(src: np.ndarray, dst: np.ndarray, rank: np.ndarray, seen: np.ndarray, vectors: np.ndarray) -> np.ndarray:
    """Of candidate links src -> dst (by ``rank`` of nearness, visible where ``seen``), the ones kept."""
    keep = seen & (rank < NEAREST)
    ang = np.floor((np.arctan2(vectors[:, 1], vectors[:, 0]) + np.pi) / (2 * np.pi) * SECTORS).astype(np.intp)
    ang = np.clip(ang, 0, SECTORS - 1)
    key = src * SECTORS + ang
    vis = np.flatnonzero(seen)
    # the first visible candidate of each (source, sector): candidates are in order of nearness
    first = vis[np.unique(key[vis], return_index=True)[1]]
    keep[first] = True
    return keep


class SparseGraph:
    """Corners linked to their visible neighbours; Dijkstra with early exit and a row cache."""

    def __init__(self, corners: np.ndarray, boxes: np.ndarray) -> None:
        self.corners = corners
        self.grid = BoxGrid(boxes)
        n = len(corners)
        nn = _nearest(corners, corners, CANDIDATES, exclude_self=True)
        src = np.repeat(np.arange(n), nn.shape[1])
        dst = nn.ravel()
        rank = np.tile(np.arange(nn.shape[1]), n)
        seen = ~self.grid.blocked(corners[src], corners[dst])
        keep = _keep(src, dst, rank, seen, corners[dst] - corners[src])
        a, b = src[keep], dst[keep]
        a, b = np.concatenate([a, b]), np.concatenate([b, a])  # links both ways
        pairs = np.unique(np.stack([a, b], axis=1), axis=0)
        w = np.hypot(*(corners[pairs[:, 1]] - corners[pairs[:, 0]]).T)
        self.adj: list[list[tuple[int, float]]] = [[] for _ in range(n)]
        for (i, j), d in zip(pairs.tolist(), w.tolist(), strict=True):
            self.adj[i].append((j, d))
        self.edges = len(pairs)
        # the same links as arrays sorted by destination, for many sources at once (:meth:`rows`)
        by_dst = np.lexsort((pairs[:, 0], pairs[:, 1]))
        self._esrc, self._edst, self._ew = pairs[by_dst, 0], pairs[by_dst, 1], w[by_dst]
        self._into = np.unique(self._edst)  # corners with a link into them
        self._starts = np.searchsorted(self._edst, self._into)
        self._rows: OrderedDict[tuple[float, float], np.ndarray] = OrderedDict()

    def attach(self, points: np.ndarray) -> list[list[tuple[int, float]]]:
        """Each point's links to the visible corners near it (empty where it sees none)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out: list[list[tuple[int, float]]] = [[] for _ in range(len(points))]
        if not len(self.corners) or not len(points):
            return out
        for k in (CANDIDATES, _FALLBACK):
            todo = [i for i, links in enumerate(out) if not links]
            if not todo:
                break
            pts = points[todo]
            nn = _nearest(pts, self.corners, k)
            src = np.repeat(np.arange(len(pts)), nn.shape[1])
            dst = nn.ravel()
            rank = np.tile(np.arange(nn.shape[1]), len(pts))
            vec = self.corners[dst] - pts[src]
            seen = ~self.grid.blocked(pts[src], self.corners[dst])
            keep = _keep(src, dst, rank, seen, vec)
            w = np.hypot(*vec.T)
            for s, d, dd in zip(src[keep].tolist(), dst[keep].tolist(), w[keep].tolist(), strict=True):
                out[todo[s]].append((d, dd))
        return out

    def _search(self, sources: list[tuple[int, float]], goals: dict[int, list[tuple[int, float]]] | None,
                best: np.ndarray | None, want_pred: bool = False,
                towards: np.ndarray | None = None) -> tuple[np.ndarray, dict[int, int]]:
        """Dijkstra from a point (its corner links ``sources``).  With ``goals`` (corner -> [(target, w)])
        it stops once every target's ``best`` can no longer improve; returns corner distances (inf
        where unsettled) and, if asked, predecessors (-1 = the source point).  With one target point
        ``towards``, A*: the straight line to it is the (admissible) heuristic."""
        inf = float("inf")
        dist = [inf] * len(self.corners)  # tentative, then final once settled
        pred: dict[int, int] = {}
        tent_pred: dict[int, int] = {}
        heap: list[tuple[float, int]] = []
        for c, d in sources:
            if d < dist[c]:
                dist[c] = d
                tent_pred[c] = -1
        h = [0.0] * len(self.corners) if towards is None else np.hypot(*(self.corners - towards).T).tolist()
        heap = [(dist[c] + h[c], c) for c in {c for c, _ in sources}]
        heapq.heapify(heap)
        settled = bytearray(len(self.corners))
        adj = self.adj
        pop, push = heapq.heappop, heapq.heappush
        bound = inf if best is None else float(best.max())
        while heap:
            f, c = pop(heap)
            if settled[c]:
                continue
            settled[c] = 1
            d = dist[c]
            if want_pred:
                pred[c] = tent_pred[c]
            if goals is not None and best is not None and c in goals:
                for t, w in goals[c]:
                    if d + w < best[t]:
                        best[t] = d + w
                bound = float(best.max())
            if f >= bound:
                break
            for nb, w in adj[c]:
                nd = d + w
                if nd < dist[nb]:
                    dist[nb] = nd
                    if want_pred:
                        tent_pred[nb] = c
                    push(heap, (nd + h[nb], nb))
        out = np.array(dist)
        out[~np.frombuffer(bytes(settled), dtype=bool)] = np.inf
        return out, pred

    def rows(self, keys: list[tuple[float, float]], links: list[list[tuple[int, float]]]) -> list[np.ndarray]:
        """Distances from each point (its ``links``) to every corner, cached per point.

        Missing rows are computed together: Bellman-Ford relaxations of every link at once for a
        batch of sources (numpy), until nothing shortens; a batch is bounded to about
        :data:`CHUNK_ELEMENTS` x 4 temporaries.
        """
        out: list[np.ndarray | None] = []
        todo: list[int] = []
        for i, key in enumerate(keys):
            hit = self._rows.get(key)
            if hit is not None:
                self._rows.move_to_end(key)
            else:
                todo.append(i)
            out.append(hit)
        n = len(self.corners)
        batch = max(1, (4 * CHUNK_ELEMENTS) // max(1, self.edges))
        for s in range(0, len(todo), batch):
            idx = todo[s : s + batch]
            dist = np.full((len(idx), n), np.inf)
            for r, i in enumerate(idx):
                for c, w in links[i]:
                    dist[r, c] = min(dist[r, c], w)
            while True:
                via = np.minimum.reduceat(dist[:, self._esrc] + self._ew[None, :], self._starts, axis=1)
                better = via < dist[:, self._into]
                if not better.any():
                    break
                sub = dist[:, self._into]
                dist[:, self._into] = np.where(better, via, sub)
            for r, i in enumerate(idx):
                row = dist[r].astype(np.float32)
                out[i] = row
                self._rows[keys[i]] = row
                if len(self._rows) > CACHE_ROWS:
                    self._rows.popitem(last=False)
        return out  # type: ignore[return-value]

    def lengths(self, a_links: list[tuple[int, float]], targets: list[list[tuple[int, float]]],
                direct: np.ndarray) -> np.ndarray:
        """Shortest lengths from one point to several (their corner links), ``direct`` where they see it."""
        best = np.asarray(direct, dtype=np.float64).copy()
        goals: dict[int, list[tuple[int, float]]] = {}
        for t, links in enumerate(targets):
            for c, w in links:
                goals.setdefault(c, []).append((t, w))
        if a_links and goals:
            self._search(a_links, goals, best)
        return best

    def path(self, a_links: list[tuple[int, float]], b_links: list[tuple[int, float]],
             towards: np.ndarray | None = None) -> list[int] | None:
        """Corner indices of a shortest path between two points (None if none)."""
        best = np.array([np.inf])
        goals: dict[int, list[tuple[int, float]]] = {}
        for c, w in b_links:
            goals.setdefault(c, []).append((0, w))
        dist, pred = self._search(a_links, goals, best, want_pred=True, towards=towards)
        if not np.isfinite(best[0]):
            return None
        end = min(((dist[c] + w, c) for c, w in b_links if np.isfinite(dist[c])), default=(np.inf, -1))[1]
        chain = [end]
        while pred.get(chain[-1], -1) != -1:
            chain.append(pred[chain[-1]])
        return chain[::-1]
