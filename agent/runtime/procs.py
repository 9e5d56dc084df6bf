"""The one process supervisor: agents and the twin as child processes, stopped by PID.

Every child is ``[sys.executable, "-m", "tendernet.agent", ...]`` (a fresh interpreter,
never a fork of a process holding a Zenoh session: ZENOH.md pitfall 3) with its own
log file, stdout and stderr both, in the supervisor's work directory.  Nothing is ever
ended by name: :meth:`Supervisor.kill` and :meth:`Supervisor.stop` signal the PIDs this
supervisor started, and ``stop`` is bounded (SIGTERM, then SIGKILL after a grace).

Readiness is a condition, not a sleep: :meth:`Supervisor.wait_for` polls a condition
(the feeder's "every robot sees every token", the twin's token) with a deadline and
fails at once, naming the child and its log, if a child dies meanwhile.

Also here, because every caller that starts a fleet on loopback needs them: the fast
loopback timing (:data:`LOOPBACK_TIMING`), :func:`free_ports` and :func:`fleet_for`.
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import cast

from tendernet.protocol.errors import RunError
from tendernet.protocol.fleet import FleetConfig, RobotEntry, TimingSettings, TwinSettings, ZenohSettings, dump_fleet
from tendernet.protocol.instance import Instance
from tendernet.protocol.types import Objective

# Loopback answers in well under a millisecond (ZENOH.md: a 10-bidder query gathers in
# ~2 ms), so half a second per round of bids is generous; 4 award retries ride out the
# chaos tests' 20 % drop rate.  The one place this is defined (CLI, tests and chaos use it).
LOOPBACK_TIMING = TimingSettings(bid_deadline_s=0.5, confirm_deadline_s=0.3, award_retries=4)
# The same lease on every node (ZENOH.md: the frozen node's own lease is the one that counts);
# 2 s detects a SIGSTOPped peer in ~1.5 s on loopback.
LOOPBACK_LEASE_MS = 2000
STOP_GRACE_S = 10.0  # SIGTERM -> SIGKILL: agents stop in well under 1 s; the twin writes its record first
KILL_WAIT_S = 10.0  # a signalled child is reaped within this (SIGKILL is immediate)
POLL_S = 0.05  # how often a readiness condition is re-checked


class NegotiationError(RunError):
    """The fleet did not allocate (or execute) in time, or a child process died."""


def wait_until(condition: Callable[[], bool], timeout_s: float, what: str | Callable[[], str],
               check: Callable[[], None] = lambda: None,
               idle: Callable[[], None] = lambda: time.sleep(POLL_S)) -> None:
    """THE bounded wait: ``check()`` (raises if a child died), then ``condition()``; between
    tries ``idle()`` (a sleep, or a feeder taking messages off its bus); a
    :class:`NegotiationError` naming ``what`` after ``timeout_s``."""
    deadline = time.monotonic() + timeout_s
    while True:
        check()
        if condition():
            return
        if time.monotonic() >= deadline:
            raise NegotiationError(f"{what() if callable(what) else what} after {timeout_s:.0f}s")
        idle()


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


def fleet_for(inst: Instance, name: str, ports: list[int], timing: TimingSettings = LOOPBACK_TIMING,
              twin: TwinSettings | None = None, objective: str | None = None) -> FleetConfig:
    """The fleet file for an instance's robots on loopback, one port each (plus an optional twin).

    ``objective``: what the fleet minimises; None = the instance's."""
    robots = [RobotEntry(id=r.id, start=r.start, speed=r.speed, capabilities=dict(r.capabilities),
                         listen=f"tcp/127.0.0.1:{p}") for r, p in zip(inst.robots, ports, strict=True)]
    return FleetConfig(name=name, robots=robots, metric=inst.metric, zenoh=ZenohSettings(lease_ms=LOOPBACK_LEASE_MS),
                       timing=timing, twin=twin or TwinSettings(),
                       # FleetConfig's fields are checked where a fleet file is decoded (load_fleet, by
                       # every process of the fleet); callers pass an `--objective` choice, or None
                       objective=cast("Objective", objective or inst.objective))


class Supervisor:
    """Child processes by id, each with a log file ``<workdir>/<id>.log``; stopped by PID."""

    def __init__(self, workdir: Path) -> None:
        self.workdir = Path(workdir)
        self.procs: dict[str, subprocess.Popen] = {}
        self.killed: set[str] = set()  # children ended on purpose by kill(): their death is no failure

    def log_path(self, child: str) -> Path:
        return self.workdir / f"{child}.log"

    def spawn(self, child: str, args: list[str]) -> subprocess.Popen:
        """Start ``python -m tendernet.agent <args>`` as child ``child`` (its log appended to)."""
        if child in self.procs and self.procs[child].poll() is None:
            raise NegotiationError(f"{child} is already running (pid {self.procs[child].pid})")
        self.workdir.mkdir(parents=True, exist_ok=True)
        with open(self.log_path(child), "ab") as log:  # the child keeps its own descriptor
            proc = subprocess.Popen([sys.executable, "-m", "tendernet.agent", *args], stdout=log,
                                    stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs[child] = proc
        self.killed.discard(child)
        return proc

    def dead(self) -> dict[str, int]:
        """child -> exit status, for every child that has exited."""
        return {c: p.returncode for c, p in self.procs.items() if p.poll() is not None}

    def check(self) -> None:
        """Raise :class:`NegotiationError` naming the children that died (not by :meth:`kill`)."""
        dead = {c: code for c, code in self.dead().items() if c not in self.killed}
        if dead:
            detail = ", ".join(f"{c} (status {code}, see {self.log_path(c)})" for c, code in sorted(dead.items()))
            raise NegotiationError(f"a process died: {detail}")

    def wait_for(self, condition: Callable[[], bool], timeout_s: float, what: str | Callable[[], str]) -> None:
        """Poll ``condition`` until it holds; fail after ``timeout_s`` or as soon as a child dies."""
        wait_until(condition, timeout_s, what, check=self.check)

    def kill(self, child: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to one child by PID; for SIGKILL/SIGTERM wait (bounded) until it is gone."""
        proc = self.procs[child]
        if proc.poll() is not None:
            return
        if sig not in (signal.SIGSTOP, signal.SIGCONT):
            self.killed.add(child)
        with contextlib.suppress(ProcessLookupError):
            os.kill(proc.pid, sig)
        if sig in (signal.SIGKILL, signal.SIGTERM):
            try:
                proc.wait(timeout=KILL_WAIT_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=KILL_WAIT_S)

    def stop(self, timeout_s: float = STOP_GRACE_S, children: list[str] | None = None) -> None:
        """SIGTERM each running child (all, or ``children``), SIGKILL what is left after ``timeout_s``."""
        procs = [p for c, p in self.procs.items() if children is None or c in children]
        for proc in procs:
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    proc.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout_s
        for proc in procs:
            try:
                proc.wait(timeout=max(0.1, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=KILL_WAIT_S)


class Fleet(Supervisor):
    """The processes of one fleet: an agent per robot (child id = robot id) and maybe the twin."""

    TWIN = "twin"  # the twin's child id (its log is twin.log)

    def __init__(self, config: FleetConfig, workdir: Path, drop: float = 0.0, seed: int = 0,
                 config_path: Path | None = None) -> None:
        super().__init__(workdir)
        self.config, self.drop, self.seed = config, drop, seed
        self.config_path = config_path

    def fleet_file(self) -> Path:
        """The fleet file the children read (written to the work directory unless one was given)."""
        if self.config_path is None:
            self.workdir.mkdir(parents=True, exist_ok=True)
            self.config_path = dump_fleet(self.config, self.workdir / "fleet.json")
        return self.config_path

    def start(self, robot_ids: list[str] | None = None) -> None:
        """Start the agents of every robot (or of ``robot_ids``)."""
        for r in self.config.robots:
            if robot_ids is None or r.id in robot_ids:
                self.start_one(r.id)

    def start_one(self, robot_id: str, path: Path | None = None, k: int | None = None) -> subprocess.Popen:
        """Start (or restart) one robot's agent; its journal is ``<workdir>/<robot>.journal.json``.

        ``k`` seeds it (default: the robot's index in the fleet file, so a restart reuses its seed).
        """
        index = [r.id for r in self.config.robots].index(robot_id)
        path = path or self.fleet_file()
        return self.spawn(robot_id, ["agent", "--fleet", self.config.name, "--robot", robot_id, "--config", str(path),
                                     "--journal", str(self.workdir / f"{robot_id}.journal.json"),
                                     "--drop", str(self.drop), "--seed", str(self.seed * 1000 + (index if k is None
                                                                                                else k))])

    def start_twin(self, events: Path | None = None, record: Path | None = None) -> subprocess.Popen:
        """Start the twin (``tendernet world``) of the fleet file's ``[twin]`` section."""
        if self.config.twin.listen is None:
            raise NegotiationError(f"fleet {self.config.name} has no [twin] listen endpoint")
        args = ["world", "--config", str(self.fleet_file())]
        if events is not None:
            args += ["--events", str(events)]
        if record is not None:
            args += ["--record", str(record)]
        return self.spawn(self.TWIN, args)

    def agents(self) -> dict[str, subprocess.Popen]:
        return {c: p for c, p in self.procs.items() if c != self.TWIN}
