"""The pymunk world: composite robots driving around shelves, arms dwelling at stops.

Each robot is a dynamic disc dragged by a kinematic control body through a pivot joint
whose force is bounded (pymunk's tank pattern), so acceleration is bounded and the
physics, not the controller, keeps robots out of shelves: shelves and walls are static
boxes.  Motion follows the roadmap's shortest path (:mod:`tendernet.sim2d.roadmap`); the chassis
is omnidirectional, so it steers straight at the next waypoint and slows only for the
last one.  The arm is simulated as dwell: each pick or place takes a seeded 5-8 s per
piece, the chassis held still; a robot carrying a load drives at its loaded speed.

Everything runs on the simulated clock ``World.time`` in fixed steps of ``dt``;
:attr:`World.events` is the ground-truth log (every move, pick and place actually
done, with simulated times).  Robot-robot contacts are recorded; a robot yields (waits)
when another robot with priority is right ahead of it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pymunk

from tendernet.protocol.twinlog import TwinEvent, TwinEventKind
from tendernet.sim2d.layout import Layout
from tendernet.sim2d.roadmap import Roadmap

ROBOT, STATIC = 1, 2
_ARRIVE_TOL = 0.05  # m: a goto is done this close to its target and nearly at rest
_STOP_SPEED = 0.05  # m/s


@dataclass(frozen=True)
class RobotSpec:
    id: str
    start: tuple[float, float]
    radius: float = 0.45
    speed_empty: float = 1.5  # Table 7: no-load speed
    speed_loaded: float = 1.0  # Table 7: loaded speed
    accel: float = 1.0  # m/s^2, bounded by the joint's force
    mass: float = 100.0


Mode = Literal["idle", "moving", "dwell"]


@dataclass(frozen=True)
class BodyState:
    """One robot's body as the world has it now (what the twin publishes as ``DriveState``)."""

    robot: str
    t: float
    x: float
    y: float
    vx: float
    vy: float
    mode: Mode
    cmd_id: str
    load: int


@dataclass
class _Robot:
    spec: RobotSpec
    body: pymunk.Body
    control: pymunk.Body
    mode: Mode = "idle"
    cmd_id: str = ""
    job_id: str = ""  # the contract the current command serves (for the log)
    waypoints: list[np.ndarray] = field(default_factory=list)
    dwell_until: float = 0.0
    dwell_kind: str = ""
    load: int = 0
    path_length: float = 0.0
    dwell_total: float = 0.0
    waiting_since: float | None = None

    @property
    def speed_limit(self) -> float:
        return self.spec.speed_loaded if self.load > 0 else self.spec.speed_empty


class World:
    """A fixed-step pymunk simulation of a fleet on a layout; deterministic for a seed."""

    def __init__(self, layout: Layout, robots: list[RobotSpec], seed: int = 0, dt: float = 0.05,
                 dwell_range: tuple[float, float] = (5.0, 8.0)) -> None:
        self.layout, self.dt, self.time = layout, dt, 0.0
        self.rng = np.random.default_rng(seed)
        self.dwell_range = dwell_range
        radius = max((r.radius for r in robots), default=layout.robot_radius)
        self.roadmap = Roadmap(layout, radius)
        self.space = pymunk.Space()
        self.space.gravity = (0.0, 0.0)
        self.space.iterations = 20
        for o in layout.obstacles:
            (x0, y0), (x1, y1) = o.min, o.max
            box = pymunk.Poly(self.space.static_body, [(x0, y0), (x1, y0), (x1, y1), (x0, y1)])
            box.collision_type, box.friction = STATIC, 0.0
            self.space.add(box)
        self.robots: dict[str, _Robot] = {}
        for spec in robots:
            body = pymunk.Body(spec.mass, pymunk.moment_for_circle(spec.mass, 0, spec.radius))
            body.position = spec.start
            shape = pymunk.Circle(body, spec.radius)
            shape.collision_type, shape.friction = ROBOT, 0.0
            control = pymunk.Body(body_type=pymunk.Body.KINEMATIC)
            control.position = spec.start
            joint = pymunk.PivotJoint(control, body, (0, 0), (0, 0))
            joint.max_bias, joint.max_force = 0.0, spec.mass * spec.accel
            self.space.add(body, shape, control, joint)
            self.robots[spec.id] = _Robot(spec, body, control)
        self.events: list[TwinEvent] = []
        self.contacts = 0
        self._ids = list(self.robots)
        self._index = {rid: k for k, rid in enumerate(self._ids)}
        self._rank = np.argsort(np.argsort(self._ids))  # priority: the smaller id goes first
        self._radius = np.array([r.spec.radius for r in self.robots.values()])
        self._pos = np.zeros((len(self._ids), 2))
        self.space.on_collision(ROBOT, ROBOT, begin=self._on_contact)

    # --- commands -----------------------------------------------------------------------

    def _log(self, robot: str, kind: TwinEventKind, cmd_id: str = "", **fields: object) -> TwinEvent:
        r = self.robots.get(robot)
        x, y = r.body.position if r is not None else (0.0, 0.0)
        job_id = fields.pop("job_id", None)
        if job_id is None:
            job_id = r.job_id if r is not None and cmd_id and cmd_id == r.cmd_id else ""
        ev = TwinEvent(t=round(self.time, 6), robot=robot, kind=kind, cmd_id=cmd_id, job_id=job_id,  # type: ignore[arg-type]
                       x=float(x), y=float(y), **fields)  # type: ignore[arg-type]
        self.events.append(ev)
        return ev

    def goto(self, robot: str, target: tuple[float, float], cmd_id: str, job_id: str = "") -> float:
        """Drive to ``target`` along the shortest collision-free path; returns its length."""
        r = self.robots[robot]
        here = tuple(r.body.position)
        start = self.roadmap.free_point(here)  # pressed against a shelf: step off it first
        path = self.roadmap.path(start, target)
        if start != here:
            path = np.vstack([np.array([here]), path])
        r.waypoints = [np.array(p) for p in path[1:]]
        length = float(np.sqrt((np.diff(path, axis=0) ** 2).sum(axis=1)).sum())
        r.mode, r.cmd_id, r.job_id, r.path_length = "moving", cmd_id, job_id, r.path_length + length
        self._log(robot, "goto", cmd_id, target=(float(target[0]), float(target[1])), length_m=length)
        return length

    def work(self, robot: str, kind: str, pieces: int, cmd_id: str, job_id: str = "") -> float:
        """Arm dwell for ``pieces`` picks (kind "pick") or places ("place"); returns the dwell."""
        r = self.robots[robot]
        dwell = float(self.rng.uniform(*self.dwell_range, size=max(pieces, 0)).sum())
        r.mode, r.cmd_id, r.job_id, r.dwell_kind = "dwell", cmd_id, job_id, kind
        r.dwell_until, r.dwell_total = self.time + dwell, r.dwell_total + dwell
        r.waypoints = []
        if kind == "pick":
            r.load += pieces
        self._log(robot, "pick" if kind == "pick" else "place", cmd_id, pieces=pieces, dwell_s=dwell)
        return dwell

    def cancel(self, robot: str) -> None:
        r = self.robots[robot]
        if r.mode != "idle":
            self._log(robot, "cancel", r.cmd_id)
        r.mode, r.waypoints, r.cmd_id = "idle", [], ""

    # --- stepping -----------------------------------------------------------------------

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        a, b = arbiter.shapes
        names = sorted(rid for rid, r in self.robots.items() if r.body in (a.body, b.body))
        self.contacts += 1
        if names:
            self._log(names[0], "contact", "", other="-".join(names[1:]))

    def _blocked_by(self, k: int, direction: np.ndarray) -> str | None:
        """Another robot with priority (a smaller id) close ahead: this one yields (waits)."""
        gap = self._pos - self._pos[k]
        dist = np.hypot(gap[:, 0], gap[:, 1])
        near = dist < 2.2 * (self._radius + self._radius[k])
        ahead = gap @ direction > 0.3 * dist
        hit = np.flatnonzero(near & ahead & (self._rank < self._rank[k]))
        return self._ids[int(hit[0])] if hit.size else None

    def _control(self, rid: str, r: _Robot) -> list[TwinEvent]:
        done: list[TwinEvent] = []
        if r.mode == "dwell":
            r.control.velocity = (0.0, 0.0)
            if self.time >= r.dwell_until - 1e-9:
                if r.dwell_kind == "place":
                    r.load = 0
                r.mode = "idle"
                done.append(self._log(rid, "done", r.cmd_id))
            return done
        if r.mode != "moving":
            r.control.velocity = (0.0, 0.0)
            return done
        pos = np.array(r.body.position)
        while len(r.waypoints) > 1 and np.hypot(*(r.waypoints[0] - pos)) < 0.15:
            r.waypoints.pop(0)  # an intermediate corner: turn towards the next one now
        target = r.waypoints[0]
        gap = target - pos
        dist = float(np.hypot(*gap))
        if len(r.waypoints) == 1 and dist < _ARRIVE_TOL and np.hypot(*r.body.velocity) < _STOP_SPEED:
            r.mode, r.waypoints = "idle", []
            r.control.velocity = (0.0, 0.0)
            done.append(self._log(rid, "arrived", r.cmd_id))
            return done
        direction = gap / max(dist, 1e-9)
        blocker = self._blocked_by(self._index[rid], direction)
        if blocker is not None:
            if r.waiting_since is None:
                r.waiting_since = self.time
                self._log(rid, "yield", r.cmd_id, other=blocker)
            if self.time - r.waiting_since < 10.0:  # bounded: then push on (a contact may follow)
                r.control.velocity = (0.0, 0.0)
                return done
        else:
            r.waiting_since = None
        speed = r.speed_limit
        if len(r.waypoints) == 1:  # slow down to stop at the target: v^2 = 2 a d
            speed = min(speed, float(np.sqrt(2.0 * r.spec.accel * 0.9 * dist)) + 0.02)
        r.control.velocity = tuple(direction * speed)
        return done

    def step(self) -> list[TwinEvent]:
        """One fixed step; returns the completions (arrived / done) that happened in it."""
        done: list[TwinEvent] = []
        self._pos = np.array([tuple(r.body.position) for r in self.robots.values()])
        for rid, r in self.robots.items():
            done += self._control(rid, r)
        self.space.step(self.dt)
        self.time += self.dt
        return done

    def run_until_idle(self, max_s: float = 10_000.0) -> None:
        end = self.time + max_s
        while self.time < end and any(r.mode != "idle" for r in self.robots.values()):
            self.step()

    def state(self, robot: str) -> BodyState:
        r = self.robots[robot]
        x, y = r.body.position
        vx, vy = r.body.velocity
        return BodyState(robot=robot, t=self.time, x=float(x), y=float(y), vx=float(vx), vy=float(vy),
                         mode=r.mode, cmd_id=r.cmd_id, load=r.load)
