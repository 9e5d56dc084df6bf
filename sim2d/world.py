"""The pymunk world: composite robots driving around shelves, arms dwelling at stops.

Each robot is a dynamic disc dragged by a kinematic control body through a pivot joint
whose force is bounded, so acceleration is bounded and the physics, not the controller,
keeps robots out of shelves (:mod:`tendernet.sim2d.bodies`).  Motion follows the roadmap's
shortest path (:mod:`tendernet.sim2d.roadmap`); the chassis is omnidirectional, so it steers
straight at the next waypoint and slows only for the last one (the control law:
:mod:`tendernet.sim2d.steering`).  The arm is simulated as dwell: a pick or place takes the
time the job gives (its stop's ``service_s``), else a seeded 5-8 s per piece, the chassis
held still; a robot carrying a load drives at its loaded speed.

Everything runs on the simulated clock ``World.time`` in fixed physics steps of ``dt``
(20 Hz), unchanged.  Control is slower and vectorised: every ``1 / control_hz`` seconds
(4 Hz) one numpy pass over all robots reads every body at once
(:mod:`tendernet.sim2d.bodyio`), advances waypoints, applies the speed limits and the
passing rule (:mod:`tendernet.sim2d.traffic`) and writes every control velocity; a
braking command held for a tick brakes for where the robot will be.  In between only
the few robots that will reach a corner or their target before the next tick are
steered, each physics step, with the same law (one by one while few, else in a batch),
so robots turn and stop at their targets as when every robot was steered every step
(a 44 m drive across the warehouse: 33.65 s against 33.40 s, stopping within the same
5 cm).  Precision: ``arrived`` and ``done`` are stamped to one physics step (0.05 s), as
before; yielding, making way and resuming happen on the control tick (0.25 s).

This module ties those together: the commands (goto, work, cancel, charge) and what
each robot is doing, the arm's dwell, the passing rule between robots, the schedule of
ticks and the event log.  It delegates the building of the space to
:mod:`tendernet.sim2d.bodies`, the path following and the control law to
:class:`~tendernet.sim2d.steering.Steering`, the state of charge to
:class:`~tendernet.sim2d.battery.Batteries`.

Battery (a fleet with ``[battery]``, ``World(battery=...)``): every body has a state of
charge drained each physics step by what it does (:mod:`tendernet.sim2d.battery`), never
below 0: a body that reaches 0 stops (its command ends, event ``empty``) and takes no
command but ``charge``.  :meth:`World.charge` is valid only at a free charger point of a
charging zone (:mod:`tendernet.protocol.chargers`; one robot per charger); the body charges
at ``charge_per_h`` to full, logged ``charge`` then ``charged``.  A loaded body is taken
to carry :data:`PIECE_KG` per piece.

:attr:`World.events` is the ground-truth log (every move, pick and place actually done,
with simulated times).  Robot-robot contacts are recorded and counted per robot.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pymunk

from tendernet.protocol.chargers import charger_points
from tendernet.protocol.energy import BatterySettings
from tendernet.protocol.twinlog import TwinEvent, TwinEventKind
from tendernet.sim2d import traffic
from tendernet.sim2d.battery import PIECE_KG as PIECE_KG  # re-exported: World's callers read it here
from tendernet.sim2d.battery import Batteries
from tendernet.sim2d.bodies import ROBOT, build_space
from tendernet.sim2d.bodies import RobotSpec as RobotSpec  # re-exported: World's callers build robots from it
from tendernet.sim2d.layout import Layout
from tendernet.sim2d.roadmap import Roadmap
from tendernet.sim2d.steering import Steering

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
    soc: float | None = None  # state of charge 0..1, with a battery


@dataclass
class _Robot:
    """What one robot is doing (its path, control velocity and battery are rows ``k`` of the world's
    :class:`Steering` and :class:`Batteries`)."""

    spec: RobotSpec
    body: pymunk.Body
    control: pymunk.Body
    k: int = 0  # row in the world's arrays
    mode: Mode = "idle"
    cmd_id: str = ""
    job_id: str = ""  # the contract the current command serves (for the log)
    goal: np.ndarray | None = None  # where the current goto goes (kept while the robot makes way)
    dwell_until: float = 0.0
    dwell_kind: str = ""
    load: int = 0
    path_length: float = 0.0
    dwell_total: float = 0.0
    waiting_since: float | None = None
    evade_from: tuple[str, ...] = ()  # making way for these robots (traffic.py)
    evade_since: float = 0.0
    parked: bool = False  # at its passing place, waiting for the other to pass
    route: list[np.ndarray] = field(default_factory=list)  # the remaining route left to make way
    retry_at: float = 0.0  # no passing place was found: do not look again before this
    contacts: int = 0
    empty: bool = False  # the battery reached 0: stopped until charged

    @property
    def speed_limit(self) -> float:
        return self.spec.speed_loaded if self.load > 0 else self.spec.speed_empty


class World:
    """A fixed-step pymunk simulation of a fleet on a layout; deterministic for a seed."""

    CONTROL_HZ = 4.0  # control ticks per simulated second (physics runs at 1 / dt)
    FINE_HZ = 20.0  # robots about to turn or stop are steered this often (every physics step)
    FINE_SCALAR = 4  # up to this many robots steered between ticks are steered one by one
    FINE_FINAL_M = 0.5  # ... and robots this close to their target (the last of the braking)
    FINE_MARGIN_M = 0.1  # a robot is steered every physics step from one tick before it must brake (+ this)
    MAX_WAIT_S = 15.0  # no robot waits longer than this for another: it pushes on
    PUSH_S = 5.0  # ... for this long, then it waits again
    EVADE_MAX_S = 30.0  # a robot making way resumes its own goal after this at the latest
    RETRY_S = 1.0  # simulated seconds between two searches for a passing place that failed

    def __init__(self, layout: Layout, robots: list[RobotSpec], seed: int = 0, dt: float = 0.05,
                 dwell_range: tuple[float, float] = (5.0, 8.0), control_hz: float | None = None,
                 battery: BatterySettings | None = None) -> None:
        self.layout, self.dt, self.time = layout, dt, 0.0
        self.battery = battery
        self.rng = np.random.default_rng(seed)
        self.dwell_range = dwell_range
        radius = max((r.radius for r in robots), default=layout.robot_radius)
        self.roadmap = Roadmap(layout, radius)
        self.space, bodies, controls = build_space(layout, robots)
        self.robots = {spec.id: _Robot(spec, bodies[k], controls[k], k=k) for k, spec in enumerate(robots)}
        self.events: list[TwinEvent] = []
        self.contacts = 0
        self._ids = list(self.robots)
        self._list = list(self.robots.values())
        self._by_body = {r.body: r for r in self._list}
        n = len(self._ids)
        # priority among moving robots: the older command goes first (so no robot waits for ever:
        # the longest waiting becomes the first), then the smaller id
        self._id_rank = np.argsort(np.argsort(self._ids))
        self._since = np.zeros(n)  # when each robot's current goto was given
        self._radius = np.array([r.spec.radius for r in self._list])
        self._dwell_next = np.inf  # the earliest end of an arm dwell
        hz = self.CONTROL_HZ if control_hz is None else control_hz
        self._every = max(1, round(1.0 / (hz * dt)))  # physics steps per control tick
        self._fine_every = max(1, round(1.0 / (self.FINE_HZ * dt)))  # ... per steering of the few near a turn
        self._steps = 0
        rs = self._list
        self._steering = Steering(self.space, [r.body for r in rs], [r.control for r in rs], [r.spec for r in rs],
                                  self.control_period, self.FINE_FINAL_M, self.FINE_MARGIN_M)
        self.space.on_collision(ROBOT, ROBOT, begin=self._on_contact)
        self.chargers = charger_points((z.min, z.max) for z in layout.zones if z.kind == "charging")
        self._batteries = Batteries(battery, n, dt, self.chargers)
        for r in self._list:
            self._set_rate(r)

    @property
    def control_period(self) -> float:
        return self._every * self.dt

    def contacts_per_robot_hour(self) -> float:
        """Robot-robot contacts (each touch counted once) per robot and simulated hour."""
        hours = self.time / 3600.0
        return self.contacts / (len(self.robots) * hours) if self.robots and hours > 0 else 0.0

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

    def _set_path(self, r: _Robot, path: np.ndarray) -> None:
        """Follow ``path`` (its first point is where the robot is)."""
        self._steering.follow(r.k, path)
        self._steer(r, report=False)  # start now, not at the next tick

    def _plan(self, r: _Robot, target: tuple[float, float]) -> np.ndarray:
        x, y = r.body.position
        here = (x, y)
        start = self.roadmap.free_point(here)  # pressed against a shelf: step off it first
        path = self.roadmap.path(start, target)
        if start != here:
            path = np.vstack([np.array([here]), path])
        return path

    def goto(self, robot: str, target: tuple[float, float], cmd_id: str, job_id: str = "") -> float:
        """Drive to ``target`` along the shortest collision-free path; returns its length."""
        r = self.robots[robot]
        self._check_charge(r)
        path = self._plan(r, target)
        length = float(np.sqrt((np.diff(path, axis=0) ** 2).sum(axis=1)).sum())
        r.mode, r.cmd_id, r.job_id, r.path_length = "moving", cmd_id, job_id, r.path_length + length
        r.goal = np.array(target, dtype=np.float64)
        self._since[r.k] = self.time
        r.evade_from, r.parked, r.waiting_since = (), False, None
        self._batteries.leave(r.k)
        self._set_rate(r)
        self._log(robot, "goto", cmd_id, target=(float(target[0]), float(target[1])), length_m=length)
        self._set_path(r, path)
        return length

    def _hold(self, r: _Robot) -> None:
        """Stop following waypoints; the chassis brakes to a standstill."""
        r.goal, r.evade_from, r.parked, r.waiting_since = None, (), False, None
        self._steering.stop(r.k)

    def work(self, robot: str, kind: str, pieces: int, cmd_id: str, job_id: str = "",
             dwell_s: float | None = None) -> float:
        """Arm dwell for ``pieces`` picks (kind "pick") or places ("place"); returns the dwell.

        ``dwell_s``: the arm's time the job gives (the catalogue's per SKU, 3 s per placed
        piece), so the twin dwells what the plan priced; None: a seeded draw from
        ``dwell_range`` per piece (5-8 s, section 4.3).
        """
        r = self.robots[robot]
        self._check_charge(r)
        self._batteries.leave(r.k)
        dwell = float(dwell_s) if dwell_s is not None else float(
            self.rng.uniform(*self.dwell_range, size=max(pieces, 0)).sum())
        self._hold(r)
        r.mode, r.cmd_id, r.job_id, r.dwell_kind = "dwell", cmd_id, job_id, kind
        r.dwell_until, r.dwell_total = self.time + dwell, r.dwell_total + dwell
        self._dwell_next = min(self._dwell_next, r.dwell_until)
        if kind == "pick":
            r.load += pieces
            self._steering.loaded[r.k] = r.load > 0
        self._set_rate(r)
        self._log(robot, "pick" if kind == "pick" else "place", cmd_id, pieces=pieces, dwell_s=dwell)
        return dwell

    def cancel(self, robot: str) -> None:
        r = self.robots[robot]
        if r.mode != "idle":
            self._log(robot, "cancel", r.cmd_id)
        self._hold(r)
        self._batteries.leave(r.k)
        r.mode, r.cmd_id = "idle", ""
        self._set_rate(r)

    # --- battery (battery.py) -----------------------------------------------------------

    def _set_rate(self, r: _Robot) -> None:
        """The body's draw for what it does now (called whenever its mode or load changes)."""
        self._batteries.set_rate(r.k, r.mode, r.dwell_kind, r.load, r.empty)

    def _check_charge(self, r: _Robot) -> None:
        if r.empty:
            raise ValueError(f"{r.spec.id}: battery empty (only charge is possible)")

    def charger_at(self, x: float, y: float) -> int:
        """The charger point at (x, y) (within CHARGER_TOL_M), or -1."""
        return self._batteries.charger_at(x, y)

    def charge(self, robot: str, cmd_id: str, job_id: str = "") -> float:
        """Charge to full at the charger the robot stands at; returns the time it takes.

        Refused (ValueError) without a battery, away from a charger, or at a charger another
        robot is charging at."""
        r = self.robots[robot]
        x, y = r.body.position
        i, soc, span = self._batteries.plug(robot, r.k, float(x), float(y))
        self._hold(r)
        r.mode, r.cmd_id, r.job_id, r.dwell_kind = "dwell", cmd_id, job_id, "charge"
        r.dwell_until = self.time + span
        self._dwell_next = min(self._dwell_next, r.dwell_until)
        self._set_rate(r)
        self._log(robot, "charge", cmd_id, soc=round(soc, 6), dwell_s=span, charger=i)
        return span

    def _drain(self, check: bool) -> list[TwinEvent]:
        """One physics step of every battery; a body that reached 0 (checked on control ticks)
        stops there.  Returns the commands that ended so."""
        out: list[TwinEvent] = []
        for k in self._batteries.drain(check):
            r = self._list[k]
            r.empty = True
            cmd = r.cmd_id if r.mode != "idle" else ""
            self._hold(r)
            r.mode = "idle"
            self._set_rate(r)
            out.append(self._log(r.spec.id, "empty", cmd, reason="battery empty"))
        return [e for e in out if e.cmd_id]

    def soc(self, robot: str) -> float | None:
        return self._batteries.soc_of(self.robots[robot].k)

    def soc_min(self, robot: str) -> float | None:
        return None if self.battery is None else float(self._batteries.soc_min[self.robots[robot].k])

    def energy_used(self, robot: str) -> float:
        """Fractions of a full charge the body has drawn (what it charged back not subtracted)."""
        return float(self._batteries.used[self.robots[robot].k])

    # --- stepping -----------------------------------------------------------------------

    def _on_contact(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        touched = [self._by_body[s.body] for s in arbiter.shapes if s.body in self._by_body]
        names = sorted(r.spec.id for r in touched)
        self.contacts += 1
        for r in touched:
            r.contacts += 1
        if names:
            self._log(names[0], "contact", "", other="-".join(names[1:]))

    def _steer(self, r: _Robot, report: bool = True) -> list[TwinEvent]:
        """One robot's control now (a new command, or its final metre between ticks).  Completions
        are reported only from :meth:`step` (``report``), whose caller publishes them: a command
        given while the robot already stands at its target completes at the next step."""
        x, y = r.body.position
        vx, vy = r.body.velocity
        return self._arrive(r) if self._steering.steer(r.k, x, y, vx, vy, r.parked, report) else []

    def _arrive(self, r: _Robot) -> list[TwinEvent]:
        self._steering.halt(r.k)
        if r.evade_from:  # at the passing place: park until the other has passed
            r.parked = True
            self._steering.park(r.k)
            return []
        self._hold(r)
        r.mode = "idle"
        self._set_rate(r)
        return [self._log(r.spec.id, "arrived", r.cmd_id)]

    def _finish_dwells(self) -> list[TwinEvent]:
        done: list[TwinEvent] = []
        nxt = np.inf
        for r in self._list:
            if r.mode != "dwell":
                continue
            if self.time >= r.dwell_until - 1e-9:
                if r.dwell_kind == "place":
                    r.load = 0
                    self._steering.loaded[r.k] = False
                r.mode = "idle"
                if r.dwell_kind == "charge":
                    self._batteries.soc[r.k], r.empty = 1.0, False
                    self._batteries.leave(r.k)
                    self._set_rate(r)
                    done.append(self._log(r.spec.id, "charged", r.cmd_id, soc=1.0))
                    continue
                self._set_rate(r)
                done.append(self._log(r.spec.id, "done", r.cmd_id))
            else:
                nxt = min(nxt, r.dwell_until)
        self._dwell_next = nxt
        return done

    def _tick(self) -> list[TwinEvent]:
        """The control of every robot at once (vectorised); the passing rule for the few in conflict."""
        s = self._steering
        pos, vel = s.io.read()
        s.pass_corners(pos)
        done = [e for k in s.arrived(pos, vel)[0] for e in self._arrive(self._list[k])]
        heading = s.headings(pos)
        parked = np.array([r.parked for r in self._list], dtype=bool)
        if any(r.evade_from for r in self._list):
            self._resume_evaders(pos, heading)
        blocked = traffic.blocking(pos, heading, self._radius, s.driving.copy())
        # set once the rule ran: a path it gives meanwhile starts against the last tick's mask
        s.wait = self._give_way(blocked, pos, heading, parked) if blocked.any() else np.zeros(len(pos), bool)
        free = (~np.any(blocked, axis=1)).tolist()
        for r in self._list:
            if r.waiting_since is not None and free[r.k]:
                r.waiting_since = None
        s.command_all(pos, vel, self.control_period)  # after the passing rule: new paths
        return done

    def _fine_step(self) -> list[TwinEvent]:
        """Between ticks: steer the robots near a corner or their target (same law, all at once)."""
        s = self._steering
        picked = s.due()
        if len(picked) <= self.FINE_SCALAR:  # a few: one by one is cheaper than a batch read and write
            done: list[TwinEvent] = []
            for k in picked:
                done += self._steer(self._list[k])
            return done
        rows = np.array(picked, dtype=np.intp)
        pos, vel = s.io.read()
        s.pass_corners(pos, rows)
        hit, rows = s.arrived(pos, vel, rows)
        done = [e for k in hit for e in self._arrive(self._list[k])]
        s.command_rows(pos, rows)
        return done

    # --- the passing rule (traffic.py) --------------------------------------------------

    def _give_way(self, blocked: np.ndarray, pos: np.ndarray, heading: np.ndarray, parked: np.ndarray) -> np.ndarray:
        wait = np.zeros(len(pos), dtype=bool)
        moving = (self._steering.driving & ~parked).tolist()
        order = np.lexsort((self._id_rank, self._since))
        rank_arr = np.empty(len(order), dtype=np.intp)
        rank_arr[order] = np.arange(len(order))
        rank = rank_arr.tolist()
        demands: dict[int, list[int]] = {}  # robot -> the robots with priority it must make way for
        for k, j in np.argwhere(blocked).tolist():
            wait[k] = True
            rj = self._list[j]
            # the arm at work (an obstacle for a bounded time), or a robot with priority on its way
            # (driving, or parked at a passing place, about to go on): k waits
            if rj.mode == "dwell" or (rj.mode == "moving" and rank[j] < rank[k]):
                continue
            bx, by = (pos[k] - pos[j]).tolist()
            hx, hy = heading[j].tolist()
            coming = moving[j] and hx * bx + hy * by > traffic.CONE * math.hypot(bx, by)
            if not moving[j] or coming:  # standing in k's way or coming at it: j makes way
                demands.setdefault(j, []).append(k)
        for j, ks in demands.items():
            self._make_way(self._list[j], [self._list[k] for k in ks], pos)
        for k in np.nonzero(wait)[0].tolist():
            r = self._list[k]
            if r.waiting_since is None:
                r.waiting_since = self.time
                others = [self._ids[j] for j in np.nonzero(blocked[k])[0]]
                self._log(r.spec.id, "yield", r.cmd_id, other=others[0] if others else "")
            elif self.time - r.waiting_since >= self.MAX_WAIT_S + self.PUSH_S:  # pushed long enough: wait afresh
                r.waiting_since = None
            elif self.time - r.waiting_since >= self.MAX_WAIT_S:  # bounded: push on (a contact may follow)
                wait[k] = False
        return wait

    def _lane(self, r: _Robot, pos: np.ndarray) -> np.ndarray:
        wps = self._steering.waypoints[r.k]
        return np.vstack([pos[r.k], *wps]) if wps and self._steering.driving[r.k] else pos[r.k : r.k + 1]

    def _make_way(self, r: _Robot, thems: list[_Robot], pos: np.ndarray) -> None:
        """``r`` drives to a passing place off the remaining paths of ``thems`` (or stays, if none is near)."""
        if r.mode == "dwell" or self.time < r.retry_at:
            return
        if r.evade_from and not r.parked and all(t.spec.id in r.evade_from for t in thems):
            return  # already on its way to a place off their lanes
        wps, driving = self._steering.waypoints[r.k], bool(self._steering.driving[r.k])
        if driving and not r.parked and not r.evade_from:
            # coming at them now, but only a robot whose own path runs through them must make way
            lane = self._lane(r, pos)
            thems = [t for t in thems if traffic.polyline_distance(pos[t.k : t.k + 1], lane)[0]
                     < r.spec.radius + t.spec.radius + traffic.LANE_M]
            if not thems:
                return
        if r.evade_from and not r.parked:  # on its way to a passing place: keep it if it is off their lanes too
            place = wps[-1][None] if wps else pos[r.k : r.k + 1]
            new = [t for t in thems if t.spec.id not in r.evade_from]
            if all(traffic.polyline_distance(place, self._lane(t, pos))[0]
                   >= r.spec.radius + t.spec.radius + traffic.CLEARANCE_M for t in new):
                r.evade_from = r.evade_from + tuple(t.spec.id for t in new)
                return
        if r.evade_from:
            thems = thems + [self.robots[i] for i in r.evade_from if i not in {t.spec.id for t in thems}]
        drop = {r.k, *(t.k for t in thems)}
        rest = [i for i in range(len(pos)) if i not in drop]
        lanes = [(self._lane(t, pos), t.spec.radius) for t in thems]
        path = traffic.passing_place(self.roadmap, pos[r.k], r.spec.radius, lanes, pos[rest], self._radius[rest])
        if path is None:
            r.retry_at = self.time + self.RETRY_S
            return
        if not r.evade_from:  # the route it leaves, to rejoin afterwards
            r.route = [w.copy() for w in wps] if r.mode == "moving" and driving else []
        r.evade_from, r.evade_since, r.parked, r.waiting_since = tuple(t.spec.id for t in thems), self.time, False, None
        self._log(r.spec.id, "yield", r.cmd_id, other=thems[0].spec.id)
        self._set_path(r, path)

    def _resume_evaders(self, pos: np.ndarray, heading: np.ndarray) -> None:
        """A robot that made way goes on once the others have passed it (or stopped), or after a bound."""
        driving = self._steering.driving
        for r in [r for r in self._list if r.evade_from]:
            k = r.k
            x, y = pos[k].tolist()
            passed = True
            for other in r.evade_from:
                them = self.robots[other]
                j = them.k
                gx, gy = x - float(pos[j, 0]), y - float(pos[j, 1])
                hx, hy = heading[j].tolist()
                far = math.hypot(gx, gy) > traffic.LOOK_AHEAD * (r.spec.radius + them.spec.radius) + 0.5
                passed = passed and (not driving[j] or them.parked or (far and gx * hx + gy * hy < 0.0))
            if not (passed and (r.parked or not driving[k])) and self.time - r.evade_since < self.EVADE_MAX_S:
                continue
            r.evade_from, r.parked = (), False
            if r.mode == "moving" and r.goal is not None:
                here = pos[k]
                if r.route and self.roadmap.visible_from(here, r.route[0][None])[0]:
                    self._set_path(r, np.vstack([here, *r.route]))  # rejoin its route where it left it
                else:
                    self._set_path(r, self._plan(r, (float(r.goal[0]), float(r.goal[1]))))
            else:
                self._hold(r)
            r.route = []

    def step(self) -> list[TwinEvent]:
        """One fixed step; returns the completions (arrived / done) that happened in it."""
        done: list[TwinEvent] = []
        if self.time >= self._dwell_next - 1e-9:
            done += self._finish_dwells()
        if self._steps % self._every == 0:
            done += self._tick()
        elif self._steering.fine and self._steps % self._fine_every == 0:
            done += self._fine_step()
        self.space.step(self.dt)
        self.time += self.dt
        self._steps += 1
        if self.battery is not None:
            done += self._drain(self._steps % self._every == 0)
        return done

    def run_until_idle(self, max_s: float = 10_000.0) -> None:
        end = self.time + max_s
        while self.time < end and any(r.mode != "idle" for r in self._list):
            self.step()

    def state(self, robot: str) -> BodyState:
        r = self.robots[robot]
        x, y = r.body.position
        vx, vy = r.body.velocity
        return BodyState(robot=robot, t=self.time, x=float(x), y=float(y), vx=float(vx), vy=float(vy),
                         mode=r.mode, cmd_id=r.cmd_id, load=r.load,
                         soc=self.soc(robot))
