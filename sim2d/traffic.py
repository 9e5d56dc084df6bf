"""Who gives way to whom, and where a robot that gives way goes: the rule that always lets someone pass.

Aisles are about one robot wide, so waiting alone deadlocks two robots that meet head
on: each waits for the other, or the one with priority pushes the other against its
joint.  The rule (:class:`tendernet.sim2d.world.World` applies it at every control tick):

* Priority is a total order: a moving robot before a parked or idle one, then the one
  whose command is older (so the robot that has waited longest becomes the first: nobody
  starves), then the smaller id.  A robot that finds one with priority close ahead of it waits; a robot dwelling at
  a shelf (its arm at work) is an obstacle everyone waits for, a bounded time.
* A robot with priority that finds a lower one close ahead in its way, coming at it or
  standing still, makes that one *evade*: the lower robot drives to a passing place, a
  free point off the remaining path of the one with priority that it can reach without
  driving through it (:func:`passing_place`), parks there until that robot has passed,
  then re-plans to its own target.  The robot with the highest priority in any group
  never waits for a moving robot, so someone always passes.
* Every wait is bounded (``World.MAX_WAIT_S``): after that a robot re-plans around the
  robots in its way, or pushes on (a contact may follow, and is counted).
"""

from __future__ import annotations

import numpy as np

from tendernet.sim2d.layout import LayoutError
from tendernet.sim2d.roadmap import Roadmap

LOOK_AHEAD = 2.2  # a robot looks this many radius sums ahead (as before: 1.98 m for two 0.45 m robots)
CONE = 0.3  # ahead: the cosine between heading and the other robot's bearing exceeds this
LANE_M = 0.15  # a robot is in another's way when its centre is this close to the lane the other sweeps
CLEARANCE_M = 0.3  # a passing place keeps this much more than the radius sum off the other's path
_RINGS = (1.2, 2.0, 3.0, 4.5, 6.5, 9.0, 12.0, 16.0, 22.0, 30.0)  # m: where passing places are looked for
_ANGLES = 16
_NEAR_M = 4.5  # the first look for a passing place stays within this
_RING_NEAR = np.concatenate([r * np.stack([np.cos(np.linspace(0, 2 * np.pi, 12, endpoint=False) + r),
                                           np.sin(np.linspace(0, 2 * np.pi, 12, endpoint=False) + r)], axis=1)
                             for r in _RINGS if r <= _NEAR_M])
_ANG = np.linspace(0.0, 2 * np.pi, _ANGLES, endpoint=False)
_RING = np.concatenate([r * np.stack([np.cos(_ANG + r), np.sin(_ANG + r)], axis=1) for r in _RINGS])  # offsets
_TRIES = 48  # candidate passing places priced with the roadmap, nearest first
_PRICED = 16  # ... of which the nearest are priced along the roadmap when none is a straight step away
_CHECKED = 6  # ... of which the shortest few are checked for not passing through the other robot


def blocking(pos: np.ndarray, heading: np.ndarray, radius: np.ndarray, active: np.ndarray) -> np.ndarray:
    """``B[k, j]``: robot j is close ahead of active robot k (its unit ``heading``), all robots at once."""
    x, y = pos[:, 0], pos[:, 1]
    gx, gy = x[None, :] - x[:, None], y[None, :] - y[:, None]  # g[k, j] = pos[j] - pos[k]
    dist = np.sqrt(gx * gx + gy * gy)
    reach = radius[:, None] + radius[None, :]
    near = (dist < LOOK_AHEAD * reach) & active[:, None]
    np.fill_diagonal(near, False)
    if not near.any():
        return near
    hx, hy = heading[:, 0:1], heading[:, 1:2]
    along = gx * hx + gy * hy
    across = np.abs(gx * hy - gy * hx)
    # ahead, and in the lane it sweeps (a robot beside the lane is passed, not waited for)
    return near & (along > CONE * dist) & (across < reach + LANE_M)


def polyline_distance(points: np.ndarray, line: np.ndarray) -> np.ndarray:
    """Distance of each point (m, 2) to a polyline (p, 2) (a single point when p = 1): (m,)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    line = np.asarray(line, dtype=np.float64).reshape(-1, 2)
    if len(line) == 1:
        return np.hypot(*(points - line[0]).T)
    a, b = line[:-1], line[1:]
    ab = b - a
    denom = np.maximum((ab**2).sum(axis=1), 1e-18)
    t = np.clip(((points[:, None, :] - a[None]) * ab[None]).sum(axis=2) / denom[None], 0.0, 1.0)
    nearest = a[None] + t[..., None] * ab[None]
    return np.hypot(*(points[:, None, :] - nearest).transpose(2, 0, 1)).min(axis=1)


def _free(roadmap: Roadmap, pts: np.ndarray, margin: float) -> np.ndarray:
    ox, oy = roadmap.layout.origin
    w, h = roadmap.layout.size
    ok = (pts[:, 0] >= ox + margin) & (pts[:, 0] <= ox + w - margin) & (pts[:, 1] >= oy + margin) \
        & (pts[:, 1] <= oy + h - margin)
    return ok & ~roadmap.inside(pts, margin)


def _off_lanes(cand: np.ndarray, radius: float, lanes: list[tuple[np.ndarray, float]], others: np.ndarray,
               others_radius: np.ndarray) -> np.ndarray:
    """Which candidate places keep clear of every lane and of every other robot."""
    ok = np.ones(len(cand), dtype=bool)
    for lane, their_radius in lanes:
        ok &= polyline_distance(cand, lane) >= radius + their_radius + CLEARANCE_M
    if len(others) and len(cand):
        gap = np.hypot(*(cand[:, None, :] - others[None]).transpose(2, 0, 1))
        ok &= (gap >= radius + others_radius[None] + 0.2).all(axis=1)
    return ok


def passing_place(roadmap: Roadmap, here: np.ndarray, radius: float, lanes: list[tuple[np.ndarray, float]],
                  others: np.ndarray, others_radius: np.ndarray) -> np.ndarray | None:
    """A path (k, 2) from ``here`` to a free point off every lane in ``lanes`` (the remaining path
    of each robot with priority, starting where it is now, and its radius), not through any of
    those robots; None if there is none near.

    ``others`` are the other robots' positions, which a passing place must not sit on.
    """
    start = np.array(roadmap.free_point((float(here[0]), float(here[1]))))
    them = np.array([lane[0] for lane, _ in lanes])
    # the path must not take this robot through the ones it makes way for
    keep_off = np.minimum(np.hypot(*(them - here).T), radius + np.array([r for _, r in lanes])) * 0.9
    for offsets, reach in ((_RING_NEAR, _NEAR_M), (_RING, _RINGS[-1])):  # near places first: cheaper, and likely
        near_corners = roadmap.corners_near(here, reach)
        cand = here + offsets if not len(near_corners) else np.vstack([here + offsets, near_corners])
        cand = cand[_free(roadmap, cand, 0.02)]
        cand = cand[_off_lanes(cand, radius, lanes, others, others_radius)]
        cand = cand[np.argsort(np.hypot(*(cand - here).T))][:_TRIES]
        # most often a step aside in a straight line will do; else paths around shelves
        for c in cand[roadmap.visible_from(start, cand)][:_CHECKED]:
            if (polyline_distance(them, np.vstack([here, start, c])) >= keep_off).all():
                return np.vstack([here, c]) if bool((start == here).all()) else np.vstack([here, start, c])
    routes = roadmap.corner_routes(start)
    if routes is not None:  # exact regime: every corner's route from here is one table row away
        total, first = routes
        ok = _off_lanes(roadmap.corners, radius, lanes, others, others_radius) & np.isfinite(total)
        for c in np.flatnonzero(ok)[np.argsort(total[ok])][:_CHECKED]:
            path = roadmap.corner_path(start, int(first[c]), int(c))
            if (polyline_distance(them, np.vstack([here, path])) >= keep_off).all():
                return path if bool((start == here).all()) else np.vstack([here, path])
    cand = cand[:_PRICED]  # no corner will do (they all lie on a lane): points around, along the roadmap
    lengths = roadmap.lengths_from(start, cand)
    for c in cand[np.argsort(lengths)][: _CHECKED]:
        try:
            path = roadmap.path((float(start[0]), float(start[1])), (float(c[0]), float(c[1])))
        except LayoutError:
            continue
        if (polyline_distance(them, np.vstack([here, path])) >= keep_off).all():
            return path if bool((start == here).all()) else np.vstack([here, path])
    return None
