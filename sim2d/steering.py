"""Path following for the pymunk world's robots: waypoints, the control law, the control velocities.

One job: given each robot's path (rows ``k``, the world's order), set the velocity of its
kinematic control body so the chassis follows it.  The chassis is omnidirectional, so
the law steers straight at the current waypoint at the speed limit and brakes only for
the last one (v^2 = 2 (0.9 a) d, with a margin); a corner counts as reached once the
robot crossed the line through it across the leg.  Two ways to run the same law:

* :meth:`Steering.steer`: one robot, plain floats (a new command, or the few robots
  steered between control ticks, where numpy's per-call cost dominates);
* :meth:`Steering.pass_corners`, :meth:`Steering.arrived`, :meth:`Steering.command_all`:
  every robot (or a batch of rows) in one numpy pass over the bodies read at once
  (:mod:`tendernet.sim2d.bodyio`).

It knows nothing of commands, dwell, batteries or the passing rule: the world
(:mod:`tendernet.sim2d.world`) gives paths, holds robots back (``wait``, a parked robot)
and completes the arrivals it reports.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import overload

import numpy as np
import pymunk

from tendernet.sim2d.bodies import RobotSpec
from tendernet.sim2d.bodyio import BodyIO

# the property's setter itself: pymunk's Body.__setattr__ is a pass-through for type checkers
# that costs more than the set, and this runs every physics step for the robots being steered.
# (mypy types a property with a setter, read off the class, as an overloaded function; at run
# time it is the property object and ``fset`` its setter: Body.velocity's own, pymunk/body.py)
_SET_VELOCITY: Callable[[pymunk.Body, tuple[float, float]], None] = pymunk.Body.velocity.fset  # type: ignore[attr-defined]
_ARRIVE_TOL = 0.05  # m: a goto is done this close to its target and nearly at rest
_STOP_SPEED = 0.05  # m/s
_CORNER_M = 0.15  # m: a corner this close counts as reached


class Steering:
    """The waypoints and control velocities of ``robots`` (rows ``k``: their ``bodies`` and ``controls``
    in ``space``), steered by one law (scalar or vectorised).

    ``final_m``: robots this close to their last waypoint are steered every physics step
    (:attr:`fine`); ``margin_m``: ... and from one control period's travel (+ this) before a corner."""

    def __init__(self, space: pymunk.Space, bodies: list[pymunk.Body], controls: list[pymunk.Body],
                 robots: list[RobotSpec], control_period: float, final_m: float, margin_m: float) -> None:
        n = len(robots)
        self.io = BodyIO(space, bodies, controls)
        self._controls = controls
        self._v_empty_f = [r.speed_empty for r in robots]
        self._v_loaded_f = [r.speed_loaded for r in robots]
        self._accel_f = [r.accel for r in robots]
        self._brake_a = 2.0 * 0.9 * np.array(self._accel_f)  # v^2 = 2 (0.9 a) d, as in law()
        self._v_empty = np.array(self._v_empty_f)
        self._v_loaded = np.array(self._v_loaded_f)
        start = np.array([r.start for r in robots], dtype=np.float64).reshape(-1, 2)
        self.loaded = np.zeros(n, dtype=bool)  # mirrors load > 0 (the speed limit); the world sets it
        self.driving = np.zeros(n, dtype=bool)  # following waypoints (a goto, or making way)
        self.tgt = start.copy()  # current waypoint
        self.prev = start.copy()  # the waypoint last passed
        self.last = np.zeros(n, dtype=bool)  # ... is the final one
        self.wait = np.zeros(n, dtype=bool)  # held back by the passing rule at the last tick (the world sets it)
        self.cmd = np.zeros((n, 2))  # the control velocities as last set
        self.fine: set[int] = set()  # steered every physics step (near a corner or the target)
        self.waypoints: list[list[np.ndarray]] = [[] for _ in range(n)]
        # per-robot mirrors of prev, tgt and last for the scalar law: reading a numpy row costs more
        self._from = [np.array(p, dtype=np.float64) for p in start.tolist()]
        self._tx, self._ty, self._last = [0.0] * n, [0.0] * n, [False] * n
        # braking from full speed takes v^2 / (2 * 0.9 a) metres (the law); the final approach is
        # steered every physics step from one control period's travel before that
        vmax = np.array([max(r.speed_empty, r.speed_loaded) for r in robots])
        self._fine_m = np.full(n, final_m)
        self._corner_m = vmax * control_period + 0.15 + margin_m
        self._fine_f, self._corner_f = self._fine_m.tolist(), self._corner_m.tolist()

    def follow(self, k: int, path: np.ndarray) -> None:
        """Follow ``path`` (its first point is where the robot is); :meth:`steer` starts it."""
        prev = np.array(path[0], dtype=np.float64)
        wps = [np.array(p, dtype=np.float64) for p in path[1:]] or [prev.copy()]
        self._from[k], self.waypoints[k] = prev, wps
        self._tx[k], self._ty[k] = wps[0].tolist()
        self._last[k] = len(wps) == 1
        self.prev[k] = prev
        self.driving[k] = True
        self.tgt[k] = wps[0]
        self.last[k] = len(wps) == 1
        self.wait[k] = False

    def stop(self, k: int) -> None:
        """Stop following waypoints; the chassis brakes to a standstill."""
        self.waypoints[k] = []
        self.driving[k] = self.wait[k] = False
        self.fine.discard(k)
        self.set_cmd(k, 0.0, 0.0)

    def halt(self, k: int) -> None:
        """Control velocity 0, no longer steered between ticks (at the target: the path stays)."""
        self.fine.discard(k)
        self.set_cmd(k, 0.0, 0.0)

    def park(self, k: int) -> None:
        """Stand at the waypoint reached, no longer driving (a passing place: the route is the world's)."""
        self.waypoints[k] = [self.tgt[k].copy()]
        self.driving[k] = False

    def set_cmd(self, k: int, cx: float, cy: float) -> None:
        _SET_VELOCITY(self._controls[k], (cx, cy))
        self.cmd[k] = (cx, cy)

    def due(self) -> list[int]:
        """The robots to steer between ticks now (driving, not held back), in row order."""
        driving, wait = self.driving, self.wait
        return [k for k in sorted(self.fine) if driving[k] and not wait[k]]

    def headings(self, pos: np.ndarray) -> np.ndarray:
        """Unit vectors from each robot towards its current waypoint."""
        gap = self.tgt - pos
        return gap / np.maximum(np.hypot(gap[:, 0], gap[:, 1]), 1e-9)[:, None]

    # --- one robot, plain floats ------------------------------------------------------------

    def law(self, k: int, x: float, y: float, vx: float, vy: float) -> tuple[float, float, bool]:
        """(control velocity, arrived) for one robot at its current waypoint: the speed limit,
        braking for the last waypoint (v^2 = 2 a d, with a margin).  Plain floats: this runs
        every physics step for the robots near a corner or their target."""
        gx, gy = self._tx[k] - x, self._ty[k] - y
        dist = math.hypot(gx, gy)
        last = self._last[k]
        if last and dist < _ARRIVE_TOL and math.hypot(vx, vy) < _STOP_SPEED:
            return 0.0, 0.0, True
        speed = self._v_loaded_f[k] if self.loaded[k] else self._v_empty_f[k]
        if last:
            speed = min(speed, math.sqrt(1.8 * self._accel_f[k] * dist) + 0.02)
        f = speed / max(dist, 1e-9)
        return gx * f, gy * f, False

    def advance(self, k: int, x: float, y: float) -> None:
        """Drop corners reached or passed (crossed the line through the corner across the leg),
        so a robot moving 0.3 m per tick never turns back for one."""
        wps = self.waypoints[k]
        popped = False
        while len(wps) > 1:
            wx, wy = self._tx[k], self._ty[k]
            px, py = self._from[k].tolist()
            if math.hypot(wx - x, wy - y) >= _CORNER_M and (x - wx) * (wx - px) + (y - wy) * (wy - py) < 0.0:
                break
            self._from[k] = wps.pop(0)
            self._tx[k], self._ty[k] = wps[0].tolist()
            popped = True
        if popped:
            self._last[k] = len(wps) == 1
            self.tgt[k] = wps[0]
            self.prev[k] = self._from[k]
            self.last[k] = self._last[k]

    def steer(self, k: int, x: float, y: float, vx: float, vy: float, hold: bool, report: bool) -> bool:
        """One robot's control now, at (x, y) moving (vx, vy); ``hold``: keep it standing.  True: it
        arrived and ``report`` asks the caller to complete that; unreported (a command given while the
        robot already stands at its target), it is held and completes at the next batch or step."""
        self.advance(k, x, y)
        cx, cy, arrived = self.law(k, x, y, vx, vy)
        if arrived and not report:
            self.set_cmd(k, 0.0, 0.0)
            self.fine.add(k)
            return False
        if arrived:
            return True
        if self.wait[k] or hold:
            cx = cy = 0.0
        self.set_cmd(k, cx, cy)
        if math.hypot(self._tx[k] - x, self._ty[k] - y) < (self._fine_f[k] if self._last[k] else self._corner_f[k]):
            self.fine.add(k)
        return False

    # --- every robot (or a batch of rows) at once ---------------------------------------------

    def pass_corners(self, pos: np.ndarray, rows: np.ndarray | None = None) -> None:
        """Corners reached or passed (a vectorised test; the few that were are popped one by one).
        ``rows`` None: every robot (whole arrays, no gathering)."""
        tgt, prev = (self.tgt, self.prev) if rows is None else (self.tgt[rows], self.prev[rows])
        p = pos if rows is None else pos[rows]
        wp, leg = tgt - p, tgt - prev
        passed = (np.hypot(wp[:, 0], wp[:, 1]) < _CORNER_M) | ((-wp * leg).sum(axis=1) >= 0.0)
        turning = (self.driving & ~self.last) if rows is None else (self.driving[rows] & ~self.last[rows])
        hit = np.nonzero(turning & passed)[0]
        for k in (hit if rows is None else rows[hit]).tolist():
            self.advance(k, float(pos[k, 0]), float(pos[k, 1]))

    @overload
    def arrived(self, pos: np.ndarray, vel: np.ndarray, rows: None = None) -> tuple[list[int], None]: ...
    @overload
    def arrived(self, pos: np.ndarray, vel: np.ndarray, rows: np.ndarray) -> tuple[list[int], np.ndarray]: ...
    def arrived(self, pos: np.ndarray, vel: np.ndarray, rows: np.ndarray | None = None) -> tuple[list[int],
                                                                                             np.ndarray | None]:
        """Robots of ``rows`` (None: all) at their final waypoint and at rest: (those rows, for the
        caller to complete, the rows still driving)."""
        sel = slice(None) if rows is None else rows
        gap = self.tgt[sel] - pos[sel]
        v = vel[sel]
        at = self.driving[sel] & self.last[sel] & (np.hypot(gap[:, 0], gap[:, 1]) < _ARRIVE_TOL) \
            & (np.hypot(v[:, 0], v[:, 1]) < _STOP_SPEED)
        hit = np.nonzero(at)[0]
        return (hit if rows is None else rows[hit]).tolist(), None if rows is None else rows[~at]

    def commands(self, pos: np.ndarray, rows: np.ndarray | None = None, ahead_s: float = 0.0,
                 vel: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(control velocities, distances to the current waypoint) of ``rows`` (None: all): the speed
        limit, braking for the last waypoint (the same law as :meth:`law`).  A command held for a
        control period brakes for where the robot will be ``ahead_s`` from now, so it is never
        above the braking curve when the per-step steering takes over."""
        sel = slice(None) if rows is None else rows
        gap = self.tgt[sel] - pos[sel]
        dist = np.hypot(gap[:, 0], gap[:, 1])
        speed = np.where(self.loaded[sel], self._v_loaded[sel], self._v_empty[sel])
        left = dist if vel is None else np.maximum(dist - np.hypot(vel[sel, 0], vel[sel, 1]) * ahead_s, 0.0)
        brake = np.sqrt(self._brake_a[sel] * left) + 0.02
        speed = np.where(self.last[sel], np.minimum(speed, brake), speed)
        cmd = gap * (speed / np.maximum(dist, 1e-9))[:, None]
        cmd[~self.driving[sel] | self.wait[sel]] = 0.0
        return cmd, dist

    def command_all(self, pos: np.ndarray, vel: np.ndarray, ahead_s: float) -> None:
        """The control tick: every robot's control velocity written at once; the robots that will
        reach a corner or brake for their target before the next tick are steered every step."""
        cmd, dist = self.commands(pos, None, ahead_s, vel)
        self.cmd = cmd
        self.io.write_controls(cmd)
        near = np.where(self.last, dist < self._fine_m, dist < self._corner_m)
        self.fine = set(np.nonzero(self.driving & near & ~self.wait)[0].tolist())

    def command_rows(self, pos: np.ndarray, rows: np.ndarray) -> None:
        """Between ticks: the control velocities of ``rows`` (the rest kept as set)."""
        cmd, _ = self.commands(pos, rows)
        self.cmd[rows] = cmd
        self.io.write_controls(self.cmd)
