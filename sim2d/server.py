"""The twin server: a :class:`tendernet.sim2d.world.World` as its own process, over Zenoh.

It steps the physics at a fixed step on a simulated clock running ``speedup`` times
faster than wall time, takes drive commands from ``tn/<fleet>/twin/<id>/cmd``, publishes
each robot's state and the clock, reports completions, and writes the ground-truth
event log (every move, pick and place actually done, with simulated times).  A command
is applied once per ``cmd_id``: a driver that repeats one gets the same completion again.
"""

from __future__ import annotations

import logging
import queue
import time
from collections import OrderedDict
from pathlib import Path
from typing import Literal

from tendernet.protocol import keys, security
from tendernet.protocol.badlog import BadMessages
from tendernet.protocol.bus import Bus, peer_config
from tendernet.protocol.fleet import FleetConfig
from tendernet.protocol.messages import Clock, DriveCommand, DriveEvent, DriveState, WireError, decode, encode, kind_of
from tendernet.protocol.twinlog import RobotRecord, TwinEvent, TwinRecord, write_events
from tendernet.protocol.twinlog import write_record as write_twin_record
from tendernet.sim2d.layout import load_layout
from tendernet.sim2d.world import RobotSpec, World

log = logging.getLogger("tendernet.twin")

MAX_STEPS_PER_LOOP = 2000  # physics steps between two looks at the commands (a slow machine falls behind, not deaf)
TRAIL_EVERY_S = 0.5  # simulated seconds between trail samples in the record
IDLE_SLEEP_S = 0.002  # wall seconds the loop yields the core each turn
REMEMBERED_COMMANDS = 10_000  # finished commands kept to answer repeats; the oldest are forgotten
MIN_RADIUS_M = 0.05  # a robot footprint smaller than this is a typo, not a robot
# the twin's events that end a command, as the drive event the agent gets
_DRIVE_KIND: dict[str, Literal["arrived", "done", "cancelled", "rejected"]] = {
    "arrived": "arrived", "done": "done", "cancelled": "cancelled", "rejected": "rejected",
    "charged": "done", "empty": "cancelled"}


def world_for(config: FleetConfig, layout_name: str | None = None, seed: int | None = None) -> World:
    layout = load_layout(layout_name or config.twin.layout)
    specs = [RobotSpec(id=r.id, start=(r.start[0], r.start[1]),
                       radius=r.radius or max(layout.robot_radius, MIN_RADIUS_M),
                       speed_empty=r.speed, speed_loaded=r.speed_loaded or r.speed * 2.0 / 3.0)
             for r in config.robots]
    return World(layout, specs, seed=config.twin.seed if seed is None else seed, battery=config.battery)


class TwinServer:
    STATE_EVERY_S = 0.05  # wall seconds between state publications

    def __init__(self, config: FleetConfig, world: World, speedup: float, record: Path | None = None,
                 events_path: Path | None = None) -> None:
        self.config, self.world, self.speedup = config, world, speedup
        self.record, self.events_path = record, events_path
        # Bounded: a long-lived twin must not grow with every command it ever ran.
        self.done_cmds: OrderedDict[tuple[str, str], DriveEvent] = OrderedDict()
        self.applied: OrderedDict[tuple[str, str], None] = OrderedDict()
        self._next_trail = 0.0
        self.trails: dict[str, list[list[float]]] = {rid: [] for rid in world.robots}
        self.socs: dict[str, list[list[float]]] = {rid: [] for rid in world.robots}  # with a battery
        self.bad = BadMessages(log, what="dropping bad drive command")  # counted per key, rate-limited
        self._n = 0
        self._written = 0

    def _id(self) -> str:
        self._n += 1
        return f"twin.{self._n}"

    def _apply(self, cmd: DriveCommand, tr: Bus) -> None:
        key = (cmd.robot, cmd.cmd_id)
        if cmd.robot not in self.world.robots:
            return
        if key in self.done_cmds:  # a repeat of a finished command: say it again
            tr.put(keys.twin_event(self.config.name, cmd.robot), encode(self.done_cmds[key]))
            return
        if key in self.applied:
            return
        self.applied[key] = None
        if len(self.applied) > REMEMBERED_COMMANDS:
            self.applied.popitem(last=False)
        try:
            if cmd.action == "goto":
                self.world.goto(cmd.robot, (cmd.x, cmd.y), cmd.cmd_id, cmd.job_id)
            elif cmd.action == "charge":
                self.world.charge(cmd.robot, cmd.cmd_id, cmd.job_id)
            elif cmd.action in ("pick", "place"):
                self.world.work(cmd.robot, cmd.action, cmd.pieces, cmd.cmd_id, cmd.job_id, cmd.dwell_s)
            else:
                self.world.cancel(cmd.robot)
                self._finish(TwinEvent(t=self.world.time, robot=cmd.robot, kind="cancelled", cmd_id=cmd.cmd_id), tr)
        except ValueError as exc:  # e.g. a target inside a shelf
            self._finish(TwinEvent(t=self.world.time, robot=cmd.robot, kind="rejected", cmd_id=cmd.cmd_id,
                                   job_id=cmd.job_id, reason=str(exc)[:200]), tr)
        except Exception:  # a world bug must not end the twin: the command is refused, the rest goes on
            log.exception("command %s for %s failed", cmd.cmd_id, cmd.robot)
            self._finish(TwinEvent(t=self.world.time, robot=cmd.robot, kind="rejected", cmd_id=cmd.cmd_id,
                                   job_id=cmd.job_id, reason="internal error in the twin"), tr)

    def _finish(self, ev: TwinEvent, tr: Bus) -> None:
        kind = _DRIVE_KIND[ev.kind]
        msg = DriveEvent(sender=keys.TWIN, msg_id=self._id(), robot=ev.robot, cmd_id=ev.cmd_id or "none", kind=kind,
                         t=ev.t, detail=ev.reason)
        self.done_cmds[(ev.robot, ev.cmd_id)] = msg
        if len(self.done_cmds) > REMEMBERED_COMMANDS:
            self.done_cmds.popitem(last=False)
        tr.put(keys.twin_event(self.config.name, ev.robot), encode(msg))

    def _publish_states(self, tr: Bus) -> None:
        f = self.config.name
        for rid in self.world.robots:
            s = self.world.state(rid)
            tr.put(keys.twin_state(f, rid), encode(DriveState(
                sender=keys.TWIN, msg_id=self._id(), robot=rid, t=s.t, x=s.x, y=s.y, vx=s.vx, vy=s.vy,
                mode=s.mode, cmd_id=s.cmd_id, load=s.load, soc=None if s.soc is None else min(max(s.soc, 0.0), 1.0))))
        tr.put(keys.twin_clock(f), encode(Clock(sender=keys.TWIN, msg_id=self._id(), t=self.world.time,
                                                speedup=self.speedup)))

    def _flush_events(self) -> None:
        if self.events_path is None:
            return
        new = self.world.events[self._written:]
        if new:
            write_events(self.events_path, new)
            self._written = len(self.world.events)

    def _take_commands(self, tr: Bus) -> None:
        while True:
            try:
                ev = tr.events.get_nowait()
            except queue.Empty:
                return
            try:
                msg = decode(ev.payload)
            except WireError as exc:
                kind, claimed = kind_of(ev.payload)
                self.bad.record(ev.key, kind, claimed, exc, time.monotonic())
                continue
            if not isinstance(msg, DriveCommand):
                continue
            if not (keys.sender_of(ev.key) == msg.sender == msg.robot):  # a robot drives only its own body
                self.bad.record(ev.key, "DriveCommand", msg.sender, f"command for {msg.robot[:64]} on a key of "
                                f"{keys.sender_of(ev.key)}", time.monotonic())
                continue
            self._apply(msg, tr)

    def _advance(self, target: float, tr: Bus) -> None:
        """Step the physics up to simulated time ``target`` (bounded per call: the loop stays responsive)."""
        steps = 0
        while self.world.time < target and steps < MAX_STEPS_PER_LOOP:
            for done in self.world.step():
                self._finish(done, tr)
            steps += 1
            if self.world.time >= self._next_trail:
                self._next_trail = self.world.time + TRAIL_EVERY_S
                for rid, r in self.world.robots.items():
                    x, y = r.body.position
                    self.trails[rid].append([round(self.world.time, 3), round(x, 3), round(y, 3)])
                    soc = self.world.soc(rid)
                    if soc is not None:
                        self.socs[rid].append([round(self.world.time, 3), round(soc, 6)])

    def run(self, stop, max_s: float | None = None) -> None:
        assert self.config.twin.listen is not None
        cfg = peer_config([self.config.twin.listen], [r.listen for r in self.config.robots] + self.config.zenoh.connect,
                          self.config.zenoh.lease_ms, self.config.zenoh.config_file,
                          security.zenoh_security(self.config, security.TWIN))
        if self.events_path is not None:
            self.events_path.write_bytes(b"")
        with Bus(cfg) as tr:
            tr.subscribe(keys.twin_cmd_all(self.config.name))
            tr.declare_token(keys.twin_alive(self.config.name))
            log.info("twin up: layout %s, %d robots, speedup %g", self.world.layout.name, len(self.world.robots),
                     self.speedup)
            wall0, sim0, next_state = time.monotonic(), self.world.time, 0.0
            while not stop.is_set() and (max_s is None or time.monotonic() - wall0 < max_s):
                self._take_commands(tr)
                self._advance(sim0 + (time.monotonic() - wall0) * self.speedup, tr)
                now = time.monotonic()
                if now >= next_state:
                    next_state = now + self.STATE_EVERY_S
                    self._publish_states(tr)
                    self._flush_events()
                time.sleep(IDLE_SLEEP_S)
            self._flush_events()
            log.info("twin stopping at simulated t=%.2f s; %d contacts (%.1f per robot-hour)", self.world.time,
                     self.world.contacts, self.world.contacts_per_robot_hour())
        if self.record is not None:
            write_record(self.record, self.world, self.trails, self.socs)


def write_record(path: Path, world: World, trails: dict[str, list[list[float]]],
                 socs: dict[str, list[list[float]]] | None = None) -> None:
    battery = world.battery is not None
    record = TwinRecord(layout=world.layout.name, t_end=world.time,
                        robots={rid: RobotRecord(radius=r.spec.radius, start=tuple(r.spec.start))  # type: ignore[arg-type]
                                for rid, r in world.robots.items()},
                        trails={rid: [tuple(p) for p in tr] for rid, tr in trails.items()},  # type: ignore[misc]
                        events=list(world.events), contacts=world.contacts,
                        contacts_per_robot_hour=round(world.contacts_per_robot_hour(), 3),
                        soc={rid: [(p[0], p[1]) for p in s] for rid, s in (socs or {}).items()} if battery else {},
                        energy_used={rid: round(world.energy_used(rid), 6) for rid in world.robots} if battery else {},
                        soc_min={rid: round(world.soc_min(rid) or 0.0, 6) for rid in world.robots} if battery else {})
    write_twin_record(path, record)
