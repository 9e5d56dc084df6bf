"""``tendernet negotiate``: one agent process per robot on loopback, orders in, a plan out.

The negotiating process itself is only an order source and an observer: it starts the
agents (``tendernet agent``, one OS process each, never forked from a process holding a
Zenoh session), joins their mesh as a peer, submits each wave of the instance as one
order (repeated until taken: an order the fault injector drops is not lost), waits until
every job of the wave is held by exactly one live robot, and reads the plan from the
robots' own contract lists.
"""

from __future__ import annotations

import contextlib
import os
import queue
import signal
import socket
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from tendernet.agent.planner import problem_from_instance, to_plan
from tendernet.agent.runtime.agent import query_contracts
from tendernet.protocol import keys
from tendernet.protocol.bus import Bus, peer_config
from tendernet.protocol.fleet import FleetConfig, RobotEntry, TimingSettings, ZenohSettings, dump_fleet
from tendernet.protocol.instance import Instance, Plan
from tendernet.protocol.messages import Contracts, JobSpec, Order, OrderState, WireError, decode, encode


class NegotiationError(RuntimeError):
    """The fleet did not allocate in time, or an agent process died."""


def free_ports(n: int, host: str = "127.0.0.1") -> list[int]:
    """n distinct free TCP ports on ``host`` (held open together so they differ)."""
    socks = []
    try:
        for _ in range(n):
            s = socket.socket()
            s.bind((host, 0))
            socks.append(s)
        return [s.getsockname()[1] for s in socks]
    finally:
        for s in socks:
            s.close()


def fleet_for(inst: Instance, name: str, ports: list[int], timing: TimingSettings) -> FleetConfig:
    robots = [RobotEntry(id=r.id, start=r.start, speed=r.speed, capabilities=dict(r.capabilities),
                         listen=f"tcp/127.0.0.1:{p}") for r, p in zip(inst.robots, ports, strict=True)]
    return FleetConfig(name=name, robots=robots, metric=inst.metric, zenoh=ZenohSettings(lease_ms=2000),
                       timing=timing)


@dataclass
class Fleet:
    """The agent processes of one fleet, started and stopped by PID."""

    config: FleetConfig
    workdir: Path
    drop: float = 0.0
    seed: int = 0
    procs: dict[str, subprocess.Popen] = field(default_factory=dict)

    def start(self, robot_ids: list[str] | None = None) -> None:
        path = dump_fleet(self.config, self.workdir / "fleet.json")
        for k, r in enumerate(self.config.robots):
            if robot_ids is not None and r.id not in robot_ids:
                continue
            self.start_one(r.id, path, k)

    def start_one(self, robot_id: str, path: Path | None = None, k: int = 0) -> subprocess.Popen:
        path = path or self.workdir / "fleet.json"
        log = open(self.workdir / f"{robot_id}.log", "ab")  # noqa: SIM115 - owned by the child
        cmd = [sys.executable, "-m", "tendernet.agent", "agent", "--fleet", self.config.name, "--robot", robot_id,
               "--config", str(path), "--journal", str(self.workdir / f"{robot_id}.journal.json"),
               "--drop", str(self.drop), "--seed", str(self.seed * 1000 + k)]
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        log.close()
        self.procs[robot_id] = proc
        return proc

    def dead(self) -> dict[str, int]:
        return {r: p.returncode for r, p in self.procs.items() if p.poll() is not None}

    def kill(self, robot_id: str, sig: int = signal.SIGKILL) -> None:
        proc = self.procs[robot_id]
        if proc.poll() is None:
            os.kill(proc.pid, sig)
            proc.wait(timeout=10)

    def stop(self, timeout_s: float = 5.0) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for proc in self.procs.values():
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=5)


class Observer:
    """A peer session that submits orders and reads what the robots hold."""

    def __init__(self, config: FleetConfig) -> None:
        self.config = config
        cfg = peer_config([], [r.listen for r in config.robots] + config.zenoh.connect, config.zenoh.lease_ms)
        self.bus = Bus(cfg)
        self._n = 0
        self.states: dict[str, OrderState] = {}

    def __enter__(self) -> Observer:
        self.bus.__enter__()
        self.bus.subscribe(keys.news_all(self.config.name))
        return self

    def drain(self) -> None:
        """Take the tenderers' order states off the queue (the latest per order wins)."""
        while True:
            try:
                event = self.bus.events.get_nowait()
            except queue.Empty:
                return
            try:
                msg = decode(event.payload)
            except WireError:
                continue
            if isinstance(msg, OrderState):
                self.states[msg.order_id] = msg

    def settled(self, order_id: str) -> bool:
        self.drain()
        state = self.states.get(order_id)
        return state is not None and state.settled

    def __exit__(self, *exc: object) -> None:
        self.bus.close()

    def next_id(self) -> str:
        self._n += 1
        return f"feeder.{os.getpid()}.{self._n}"

    def live(self) -> set[str]:
        robots = set()
        for key in self.bus.live_tokens(keys.alive_all(self.config.name)):
            robot = keys.robot_of(key)
            if robot:
                robots.add(robot)
        return robots

    def wait_for(self, robots: set[str], timeout_s: float, fleet: Fleet | None = None) -> None:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if fleet is not None and fleet.dead():
                raise NegotiationError(f"agent process died: {fleet.dead()}")
            if robots <= self.live():
                return
            time.sleep(0.1)
        raise NegotiationError(f"robots not live after {timeout_s:.0f}s: {sorted(robots - self.live())}")

    def contracts(self) -> dict[str, Contracts]:
        return query_contracts(self.bus, self.config.name, self.live())

    def submit(self, order: Order) -> None:
        self.bus.put(keys.order(self.config.name, order.order_id), encode(order))


def holders(contracts: dict[str, Contracts], order_id: str | None = None) -> dict[str, list[str]]:
    """job -> robots holding it, for one order (job ids are unique within an order only)."""
    out: dict[str, list[str]] = {}
    for robot, c in contracts.items():
        for h in c.contracts:
            if order_id is None or h.order_id == order_id:
                out.setdefault(h.job.job_id, []).append(robot)
    return out


def allocate_wave(obs: Observer, order: Order, expected: set[str], timeout_s: float,
                  fleet: Fleet | None = None, resend_s: float = 1.0, settled: bool = True) -> dict[str, Contracts]:
    """Submit an order (again every ``resend_s``) until each expected job has exactly one holder
    and (with ``settled``) its tenderer reports the plan settled (improvement step done)."""
    deadline = time.monotonic() + timeout_s
    next_send = 0.0
    while time.monotonic() < deadline:
        if fleet is not None and fleet.dead():
            raise NegotiationError(f"agent process died: {fleet.dead()}")
        now = time.monotonic()
        if now >= next_send:
            obs.submit(order)
            next_send = now + resend_s
        contracts = obs.contracts()
        held = holders(contracts, order.order_id)
        if all(len(held.get(j, [])) == 1 for j in expected) and (not settled or obs.settled(order.order_id)):
            return contracts
        time.sleep(0.1)
    held = holders(obs.contracts(), order.order_id)
    missing = sorted(j for j in expected if len(held.get(j, [])) != 1)
    if not missing:
        raise NegotiationError(f"order {order.order_id}: allocated, but its tenderer never said settled "
                               f"within {timeout_s:.0f}s")
    detail = ", ".join(f"{j} held by {'+'.join(held.get(j, [])) or 'nobody'}" for j in missing[:8])
    raise NegotiationError(f"order {order.order_id}: not allocated after {timeout_s:.0f}s ({detail})")


def jobs_of(inst: Instance, wave: int) -> list[JobSpec]:
    return [JobSpec(job_id=t.id, kind=t.kind, at=t.at, requires=dict(t.requires), service_s=t.service_s)
            for t in inst.tasks if t.wave == wave]


def plan_from_contracts(inst: Instance, contracts: dict[str, Contracts], method: str, seed: int,
                        wall_s: float) -> Plan:
    problem = problem_from_instance(inst)
    index = {tid: j for j, tid in enumerate(problem.task_ids)}
    routes = []
    for rid in problem.robot_ids:
        held = contracts.get(rid)
        routes.append([problem.node(index[h.job.job_id]) for h in held.contracts] if held else [])
    assigned = {problem.task_of(n) for r in routes for n in r}
    unassigned = [j for j in range(problem.n_tasks) if j not in assigned]
    return to_plan(problem, inst, routes, unassigned, method, seed, wall_s)


def negotiate(inst: Instance, drop: float = 0.0, seed: int = 0, timeout_s: float = 120.0,
              workdir: Path | None = None, timing: TimingSettings | None = None,
              progress=lambda wave, n: None) -> Plan:
    """Allocate ``inst`` with one agent process per robot over Zenoh on loopback."""
    t0 = time.monotonic()
    timing = timing or TimingSettings(bid_deadline_s=0.5, confirm_deadline_s=0.3, award_retries=4)
    with contextlib.ExitStack() as stack:
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="tendernet-")))
        config = fleet_for(inst, f"neg{os.getpid()}", free_ports(len(inst.robots)), timing)
        fleet = Fleet(config, workdir, drop=drop, seed=seed)
        stack.callback(fleet.stop)
        fleet.start()
        obs = stack.enter_context(Observer(config))
        everyone = {r.id for r in inst.robots}
        obs.wait_for(everyone, timeout_s=30.0, fleet=fleet)
        time.sleep(1.0)  # let the robots see each other's tokens too before the first order
        unassignable = {t.id for t in inst.tasks
                        if not any(all(r.capabilities.get(k, 0) >= v for k, v in t.requires.items())
                                   for r in inst.robots)}
        contracts: dict[str, Contracts] = {}
        for wave in sorted({t.wave for t in inst.tasks}):
            jobs = jobs_of(inst, wave)
            order = Order(sender="feeder", msg_id=obs.next_id(), order_id=f"wave{wave}", jobs=jobs)
            expected = {j.job_id for j in jobs} - unassignable
            contracts = allocate_wave(obs, order, expected, timeout_s, fleet)
            progress(wave, len(jobs))
        return plan_from_contracts(inst, contracts, "runtime-aga-cnp", seed, time.monotonic() - t0)
