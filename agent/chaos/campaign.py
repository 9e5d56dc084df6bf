"""Runs of chaos scenarios: one seeded run (:func:`run_one`), many (:func:`campaign`), the table.

One run: a seeded random instance (heterogeneous capabilities) and a fleet of real agent
processes (on loopback, or one network namespace per robot host for the partition
scenarios), one order submitted the way ``tendernet order`` does (repeated every second
until every job is held once and its tenderer says settled), the scenario's faults at
their phase, then a convergence window in which the :class:`~.observer.Observer` polls
the invariant.  A run passes when the invariant holds continuously for
:attr:`Windows.stable_s`, at least :attr:`Windows.settle_min_s` after the last fault
ended; it fails with the last snapshot's violations when :attr:`Windows.converge_s`
passes first.  Recovery time is the fault to the first moment every job is held once
again (after the fault first broke that).

A failing run's logs, journals, fleet file, timeline and verdict are kept under the
``keep`` folder with the command that replays it (same seed: same instance, same victim,
same message faults; process timing on a shared machine is not replayable bit for bit).
"""

from __future__ import annotations

import argparse
import contextlib
import itertools
import json
import os
import random
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import assert_never

import msgspec
import numpy as np

from tendernet.agent.catalog import random_instance
from tendernet.agent.chaos.faults import ProcessFault, corrupt_journal
from tendernet.agent.chaos.netns import NetLab, unavailable
from tendernet.agent.chaos.observer import Observer, Snapshot, Verdict
from tendernet.agent.chaos.scenarios import Scenario, by_name
from tendernet.agent.roles.election import tenderer_of
from tendernet.agent.runtime.feeder import ORDER_RESEND_S, FleetClient, jobs_of
from tendernet.agent.runtime.procs import LOOPBACK_TIMING, Fleet, NegotiationError, fleet_for, free_ports
from tendernet.protocol.fleet import FleetConfig, dump_fleet
from tendernet.protocol.instance import Instance

__all__ = ["RunResult", "Windows", "campaign", "run_one", "summarize"]

ORDER_ID = "o1"
# the observer's own session can be left with a dead link, like a robot's (see _observer_sees_all)
OBSERVER_BLIND_S = 4.0
OBSERVER_REOPEN_EVERY_S = 10.0
_names = itertools.count()


@dataclass(frozen=True)
class Windows:
    """How long a run waits for what (seconds)."""

    ready_s: float = 40.0  # every robot sees every other
    phase_s: float = 60.0  # the phase a fault waits for
    settle_min_s: float = 6.0  # watch at least this long after the last fault ended
    stable_s: float = 4.0  # the invariant must hold this long without a break
    converge_s: float = 30.0  # give up this long after the last fault ended
    poll_s: float = 0.1  # between two snapshots (a snapshot itself takes ms, up to 1 s with a frozen peer)


@dataclass
class RunResult:
    scenario: str
    seed: int
    robots: int
    tasks: int
    violations: dict[str, int] = field(default_factory=dict)
    recovery_s: float | None = None  # fault -> every job held once again for good (the stable window's start)
    first_recovery_s: float | None = None  # fault -> every job held once again the first time (it may break again)
    allocate_s: float | None = None  # order submitted -> every job held once (the first time)
    wall_s: float = 0.0
    verdict: str = ""
    examples: list[str] = field(default_factory=list)
    timeline: list[str] = field(default_factory=list)
    replay: str = ""
    kept: str | None = None
    skipped: str | None = None

    @property
    def ok(self) -> bool:
        return self.skipped is None and not self.violations


def replay_command(name: str, seed: int, robots: int, tasks: int, keep: Path | None) -> str:
    cmd = f"tendernet chaos {name} --runs 1 --seed {seed} --robots {robots} --tasks {tasks}"
    return cmd + (f" --keep {keep}" if keep is not None else "")


# --- the fleet -------------------------------------------------------------------------------


class ChaosFleet(Fleet):
    """A :class:`Fleet` whose agents get the scenario's message faults and, per child, a
    command prefix (``ip netns exec HOST`` for a robot host's namespace)."""

    def __init__(self, config: FleetConfig, workdir: Path, drop: float, seed: int, faults: str = "",
                 prefixes: dict[str, list[str]] | None = None) -> None:
        super().__init__(config, workdir, drop=drop, seed=seed)
        self.faults = faults
        self.prefixes = prefixes or {}

    def spawn(self, child: str, args: list[str]) -> subprocess.Popen:
        if self.faults and args and args[0] == "agent":
            args = [*args, "--faults", self.faults]
        if child in self.procs and self.procs[child].poll() is None:
            raise NegotiationError(f"{child} is already running (pid {self.procs[child].pid})")
        self.workdir.mkdir(parents=True, exist_ok=True)
        with open(self.log_path(child), "ab") as log:  # the child keeps its own descriptor
            proc = subprocess.Popen([*self.prefixes.get(child, []), sys.executable, "-m", "tendernet.agent", *args],
                                    stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        self.procs[child] = proc
        self.killed.discard(child)
        return proc


def lab_fleet(inst: Instance, name: str, lab: NetLab) -> FleetConfig:
    """The instance's fleet with robot k listening on host k of the lab (multi-host style)."""
    config = fleet_for(inst, name, [1] * len(inst.robots))
    robots = [msgspec.structs.replace(r, listen=lab.endpoint(k)) for k, r in enumerate(config.robots)]
    return msgspec.structs.replace(config, robots=robots)


# --- one run ---------------------------------------------------------------------------------


class _Run:
    """The state of one run while it goes (see the module docstring)."""

    def __init__(self, sc: Scenario, seed: int, inst: Instance, config: FleetConfig, fleet: ChaosFleet,
                 client: FleetClient, windows: Windows, lab: NetLab | None) -> None:
        self.sc, self.seed, self.inst, self.config, self.fleet = sc, seed, inst, config, fleet
        self.client, self.w, self.lab = client, windows, lab
        self.rng = random.Random(f"tendernet-chaos/{sc.name}/{seed}")
        self.jobs = [j for w in sorted({t.wave for t in inst.tasks}) for j in jobs_of(inst, w)]
        self.order = client.order(ORDER_ID, self.jobs)
        self.obs = Observer(client, config, {ORDER_ID: self.jobs})
        self.t0 = time.monotonic()
        self.events: list[str] = []
        self.feeding = False
        self.fed = False  # the feeder saw every job held once and the order settled: it stopped resending
        self.next_send = 0.0
        self.snap: Snapshot | None = None
        self.v = Verdict()
        self.t_submit: float | None = None
        self.t_fault: float | None = None
        self.broken = False  # the invariant broke after the fault
        self.recovery_s: float | None = None  # the first time every job was held again
        self.held_again_s: float | None = None  # ... and stayed so (a run that passes)
        self.allocate_s: float | None = None
        self.crashed: set[str] = set()
        self.impostor: str | None = None
        self.extra: Counter[str] = Counter()
        self.unseen_since: dict[str, float] = {}  # running robot -> since when this observer misses it
        self.observer_reopened_at = -OBSERVER_REOPEN_EVERY_S

    def say(self, text: str) -> None:
        self.events.append(f"{time.monotonic() - self.t0:7.2f}s {text}")

    # --- the loop's one step -------------------------------------------------------------

    def tick(self, poll_s: float | None = None) -> None:
        now = time.monotonic()
        if self.feeding and not self.fed and now >= self.next_send:
            self.client.submit(self.order)
            self.next_send = now + ORDER_RESEND_S
        self.snap = self.obs.snapshot()
        self.v = self.obs.verdict(self.snap)
        now = time.monotonic()
        if self.v.good and self.t_submit is not None and self.allocate_s is None:
            self.allocate_s = now - self.t_submit
            self.say(f"every job held once ({self.v.expected} jobs), {self.allocate_s:.2f} s after submitting")
        if self.t_fault is not None:
            if not self.v.good:
                self.broken = True
            elif self.recovery_s is None:
                self.recovery_s = now - self.t_fault if self.broken else 0.0
                self.say(f"recovered: every job held once again, {self.recovery_s:.2f} s after the fault")
        if self.feeding and not self.fed and self.v.good and self.client.settled(ORDER_ID):
            self.fed = True
            self.say("order allocated and settled: the feeder stops resending")
        self._check_children()
        self.client.pump(self.w.poll_s if poll_s is None else poll_s)

    def _check_children(self) -> None:
        for child, code in self.fleet.dead().items():
            if child not in self.fleet.killed and child != self.impostor and child not in self.crashed:
                self.crashed.add(child)
                self.say(f"agent {child} exited by itself (status {code})")

    def idle(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.tick(min(self.w.poll_s, max(0.0, end - time.monotonic())))

    def submit(self) -> None:
        self.feeding = True
        self.t_submit = time.monotonic()
        self.say(f"order {ORDER_ID} submitted ({len(self.jobs)} jobs)")

    # --- phases and victims ----------------------------------------------------------------

    def reached(self, phase: str) -> bool:
        if phase in ("ready", "start"):
            return True
        settled = self.fed
        if phase == "settled":
            return settled
        return self.v.held_once >= max(1, self.v.expected // 4) and not settled  # allocating

    def wait_phase(self, phase: str) -> bool:
        deadline = time.monotonic() + self.w.phase_s
        if phase == "start":
            self.idle(0.3)
        while not self.reached(phase):
            if phase == "allocating" and self.fed:
                return False
            if time.monotonic() >= deadline:
                return False
            self.tick(0.02 if phase == "allocating" else None)
        return True

    def holdings(self) -> dict[str, int]:
        assert self.snap is not None
        out = {r: 0 for r in self.snap.live}
        for a in self.snap.answers:
            if a.robot in self.snap.live:
                out[a.robot] = out.get(a.robot, 0) + sum(1 for h in a.contracts if h.order_id == ORDER_ID
                                                          and not h.done)
        return out

    def tenderer(self) -> str:
        assert self.snap is not None
        live = self.snap.live
        tendering = sorted({a.robot for a in self.snap.answers if ORDER_ID in a.tendering and a.robot in live})
        if tendering:
            return tendering[0]
        return tenderer_of(ORDER_ID, self.snap.live) or self.config.robots[0].id  # nobody says: the election's pick

    def victim(self, target: str) -> str:
        alive = [r.id for r in self.config.robots if r.id not in self.fleet.killed]
        if target == "any":
            return self.rng.choice(alive)
        if target == "tenderer":
            return self.tenderer()
        tenderer = self.tenderer()
        held = self.holdings()
        others = [r for r in alive if r != tenderer] or alive
        pick = max if target == "contractor" else min
        best = pick(held.get(r, 0) for r in others)
        return self.rng.choice([r for r in others if held.get(r, 0) == best])

    def index(self, robot: str) -> int:
        return [r.id for r in self.config.robots].index(robot)

    # --- faults ----------------------------------------------------------------------------

    def apply(self, f: ProcessFault) -> None:
        """Carry out one fault, for its duration.

        The actions are a closed type (``faults.Action``): every one has its branch, and one
        without (a new action added to the type but not here) fails loudly, before doing
        anything, instead of being skipped as if it had been carried out (mypy flags it first).
        """
        action = f.action
        if action == "impostor":
            self.start_impostor(self.victim(f.target))
        elif action == "split":
            assert self.lab is not None
            n = len(self.config.robots)
            ks = sorted(self.rng.sample(range(n), n // 2))
            self.mark_fault(f"split: {', '.join(self.config.robots[k].id for k in ks)} on another bridge")
            self.lab.split(ks)
            self.idle(f.seconds)
            self.lab.join(ks)
            self.say("split healed")
        elif action == "kill":
            victim, what = self.aim(f.target)
            self.mark_fault(f"SIGKILL {what}")
            self.fleet.kill(victim)
        elif action == "stop":
            victim, what = self.aim(f.target)
            self.mark_fault(f"SIGSTOP {what} for {f.seconds:g} s")
            self.fleet.kill(victim, signal.SIGSTOP)
            try:
                self.idle(f.seconds)
            finally:
                self.fleet.kill(victim, signal.SIGCONT)
            self.say(f"SIGCONT {victim}")
        elif action == "restart":
            victim, what = self.aim(f.target)
            self.mark_fault(f"SIGKILL {what}, restart in {f.seconds:g} s")
            self.fleet.kill(victim)
            self.idle(f.seconds)
            self.corrupt(victim, f)
            self.fleet.start_one(victim)
            self.say(f"restarted {victim} with its journal")
        elif action == "fleet-restart":
            victim, what = self.aim(f.target)
            self.mark_fault(f"every agent stopped (SIGTERM); then {f.journal or 'no'} damage to the journal of {what}")
            self.fleet.stop(children=[r.id for r in self.config.robots])
            self.fleet.killed.update(r.id for r in self.config.robots)
            self.corrupt(victim, f)
            self.idle(f.seconds)
            self.fleet.start()
            self.say("every agent started again")
        elif action == "cut":
            victim, what = self.aim(f.target)
            assert self.lab is not None
            self.mark_fault(f"link of {what} down for {f.seconds:g} s")
            self.lab.cut(self.index(victim))
            try:
                self.idle(f.seconds)
            finally:
                self.lab.heal(self.index(victim))
            self.say(f"link of {victim} up")
        else:
            assert_never(action)

    def aim(self, target: str) -> tuple[str, str]:
        """The robot a fault hits, and how the timeline names it."""
        victim = self.victim(target)
        return victim, f"{target} {victim} ({self.holdings().get(victim, 0)} jobs held)"

    def mark_fault(self, text: str) -> None:
        if self.t_fault is None:
            self.t_fault = time.monotonic()
        self.say(text)

    def corrupt(self, robot: str, f: ProcessFault) -> None:
        if f.journal is None:
            return
        path = self.fleet.workdir / f"{robot}.journal.json"
        size = corrupt_journal(path, f.journal, self.rng)
        self.say(f"journal of {robot}: {f.journal} ({size} bytes left)")

    def start_impostor(self, robot: str) -> None:
        """A second agent with ``robot``'s id, listening on another endpoint, its own journal."""
        k = self.index(robot)
        if self.lab is not None:
            listen = self.lab.endpoint(k, port=7448)
            self.fleet.prefixes[f"impostor-{robot}"] = self.lab.prefix(k)
        else:
            listen = f"tcp/127.0.0.1:{free_ports(1)[0]}"
        robots = [msgspec.structs.replace(r, listen=listen) if r.id == robot else r for r in self.config.robots]
        path = dump_fleet(msgspec.structs.replace(self.config, robots=robots), self.fleet.workdir / "impostor.json")
        self.impostor = f"impostor-{robot}"
        self.fleet.spawn(self.impostor, ["agent", "--robot", robot, "--config", str(path), "--journal",
                                         str(self.fleet.workdir / f"{self.impostor}.journal.json"),
                                         "--seed", str(self.seed * 1000 + 999)])
        self.mark_fault(f"impostor started: a second agent for {robot} on {listen}")
        self.idle(3.0)

    # --- the end ---------------------------------------------------------------------------

    def _observer_sees_all(self, now: float) -> None:
        """After the faults: a robot whose process runs but which this observer has not seen (no
        token, or no answer to its contracts query) for OBSERVER_BLIND_S says the observer's own
        session has a dead link (Zenoh 1.10.2 after a healed split, as the robots' MUTE check):
        it opens its session again, so it never reports a job "lost" that a robot it cannot see
        holds (partition-half seed 7002: every job held once in the journals, three reported lost)."""
        assert self.snap is not None
        answered = {a.robot for a in self.snap.answers}
        for r in self.config.robots:
            proc = self.fleet.procs.get(r.id)
            running = proc is not None and proc.poll() is None and r.id not in self.fleet.killed
            if running and not (r.id in self.snap.live and r.id in answered):
                self.unseen_since.setdefault(r.id, now)
            else:
                self.unseen_since.pop(r.id, None)
        blind = sorted(r for r, t in self.unseen_since.items() if now - t >= OBSERVER_BLIND_S)
        if blind and now - self.observer_reopened_at >= OBSERVER_REOPEN_EVERY_S:
            self.observer_reopened_at = now
            self.unseen_since.clear()
            self.say(f"observer: {', '.join(blind)} running but unseen here for {OBSERVER_BLIND_S:.0f} s: "
                     "it opens its session again")
            self.client.bus.reopen()

    def converge(self) -> tuple[bool, float]:
        t_end = time.monotonic()
        stable_since: float | None = None
        while True:
            self.tick()
            now = time.monotonic()
            self._observer_sees_all(now)
            stable_since = (stable_since or now) if self.v.good else None
            if stable_since is not None and now - t_end >= self.w.settle_min_s \
                    and now - stable_since >= self.w.stable_s:
                if self.t_fault is not None:
                    self.held_again_s = max(0.0, stable_since - self.t_fault) if self.broken else 0.0
                return True, now - t_end
            if now - t_end >= self.w.converge_s:
                return False, now - t_end


def _run(sc: Scenario, seed: int, robots: int, tasks: int, workdir: Path, windows: Windows,
         lab: NetLab | None) -> RunResult:
    t0 = time.monotonic()
    res = RunResult(sc.name, seed, robots, tasks)
    inst = random_instance(robots, tasks, seed, kinds=2)
    name = f"chaos{os.getpid() % 100000}x{next(_names)}"
    if lab is not None:
        config = lab_fleet(inst, name, lab)
        prefixes = {r.id: lab.prefix(k) for k, r in enumerate(config.robots)}
    else:
        config = fleet_for(inst, name, free_ports(robots), LOOPBACK_TIMING)
        prefixes = {}
    fleet = ChaosFleet(config, workdir, sc.drop, seed, sc.messages, prefixes)
    run: _Run | None = None
    try:
        fleet.start()
        with FleetClient(config) as client:
            run = _Run(sc, seed, inst, config, fleet, client, windows, lab)
            try:
                client.wait_ready(timeout_s=windows.ready_s)
            except NegotiationError as exc:
                run.say(f"never ready: {exc}")
                res.violations = {"stalled": 1}
                return res
            run.say(f"{robots} robots see each other ({sc.describe()})")
            faults = list(sc.faults)
            for f in [f for f in faults if f.phase == "ready"]:
                run.apply(f)
            run.submit()
            stalled = False
            for f in [f for f in faults if f.phase != "ready"]:
                if not run.wait_phase(f.phase):
                    run.say(f"phase {f.phase} never came ({run.v.summary()})")
                    stalled = True
                    break
                run.say(f"phase {f.phase}: {run.v.held_once}/{run.v.expected} held")
                run.apply(f)
            only_messages = not faults or all(f.phase == "ready" for f in faults)
            if only_messages and not run.wait_phase("settled"):  # the faults are in the messages
                run.say(f"never settled ({run.v.summary()})")
                stalled = True
            held, after = run.converge()
            res.verdict = run.v.summary()
            res.examples = list(run.v.examples)
            if not held:
                res.violations = dict(run.v.violations) or {"unstable": 1}
                run.say(f"invariant broken {after:.1f} s after the last fault: {run.v.summary()}")
            else:
                run.say(f"invariant holds ({run.v.summary()}), stable {windows.stable_s:g} s")
            if stalled:
                res.violations["stalled"] = 1
            if run.crashed:
                res.violations["crashed"] = len(run.crashed)
            if run.impostor is not None:
                proc = fleet.procs[run.impostor]
                if proc.poll() is None:
                    res.violations["identity"] = res.violations.get("identity", 0) + 1
                    run.say(f"{run.impostor} still running: two agents for one id")
                else:
                    run.say(f"{run.impostor} exited (status {proc.returncode})")
            res.first_recovery_s, res.allocate_s = run.recovery_s, run.allocate_s
            res.recovery_s = run.held_again_s if held else None
    finally:
        for proc in fleet.procs.values():  # a stopped child cannot take its SIGTERM
            if proc.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    os.kill(proc.pid, signal.SIGCONT)
        fleet.stop(timeout_s=5.0)
        if run is not None:
            res.timeline = run.events
        res.wall_s = time.monotonic() - t0
    return res


def run_one(sc: Scenario, seed: int, robots: int = 5, tasks: int = 24, keep: Path | None = None,
            windows: Windows = Windows(), keep_passing: bool = False) -> RunResult:
    """One seeded run of ``sc``; a failing one (or any, with ``keep_passing``) is kept under ``keep``."""
    replay = replay_command(sc.name, seed, robots, tasks, keep)
    if sc.netns and (reason := unavailable()):
        return RunResult(sc.name, seed, robots, tasks, skipped=reason, replay=replay)
    workdir = Path(tempfile.mkdtemp(prefix=f"tendernet-chaos-{sc.name}-"))
    try:
        if sc.netns:
            res = _run_in_lab(sc, seed, robots, tasks, workdir, windows)
        else:
            res = _run(sc, seed, robots, tasks, workdir, windows, None)
        res.replay = replay
        if keep is not None and (not res.ok or keep_passing):
            res.kept = str(_keep(res, workdir, keep))
        return res
    finally:
        shutil.rmtree(workdir, ignore_errors=True)


def _keep(res: RunResult, workdir: Path, keep: Path) -> Path:
    dest = keep / f"{res.scenario}-seed{res.seed}"
    if dest.exists():
        shutil.rmtree(dest)
    shutil.copytree(workdir, dest, ignore=shutil.ignore_patterns("*.tmp", "result.json"))
    res.kept = str(dest)
    (dest / "REPLAY").write_text(res.replay + "\n")
    (dest / "run.json").write_text(json.dumps(asdict(res), indent=1) + "\n")
    (dest / "timeline.txt").write_text("\n".join(res.timeline) + "\n")
    return dest


# --- runs inside a lab of network namespaces -------------------------------------------------

LAB_RUN_TIMEOUT_S = 400.0  # one run inside a lab, bounded whatever happens


def _run_in_lab(sc: Scenario, seed: int, robots: int, tasks: int, workdir: Path, windows: Windows) -> RunResult:
    """Create the lab, run :func:`_run` in its bridge namespace (where the observer can reach
    every host), read the result back, delete the lab."""
    out = workdir / "result.json"
    with NetLab(robots) as lab:
        args = [*lab.observer_prefix(), sys.executable, "-m", "tendernet.agent.chaos.campaign", "--lab", lab.name,
                "--scenario", sc.name, "--seed", str(seed), "--robots", str(robots), "--tasks", str(tasks),
                "--workdir", str(workdir), "--out", str(out), "--windows", json.dumps(asdict(windows))]
        with open(workdir / "observer.log", "ab") as log:
            proc = subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        try:
            proc.wait(timeout=LAB_RUN_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.send_signal(signal.SIGTERM)  # its finally stops the fleet
            try:
                proc.wait(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(timeout=10)
    if not out.exists():
        tail = (workdir / "observer.log").read_text(errors="replace")[-600:]
        return RunResult(sc.name, seed, robots, tasks, violations={"stalled": 1},
                         verdict=f"the run in the lab ended without a result: {' '.join(tail.split())}")
    return RunResult(**json.loads(out.read_text()))


def _worker(argv: list[str]) -> int:
    """``python -m tendernet.agent.chaos.campaign --lab NAME ...``: one run, inside the lab."""
    p = argparse.ArgumentParser(prog="tendernet.agent.chaos.campaign")
    for opt in ("--lab", "--scenario", "--workdir", "--out", "--windows"):
        p.add_argument(opt, required=True)
    for opt in ("--seed", "--robots", "--tasks"):
        p.add_argument(opt, type=int, required=True)
    a = p.parse_args(argv)
    signal.signal(signal.SIGTERM, lambda *_: (_ for _ in ()).throw(KeyboardInterrupt()))
    lab = NetLab(a.robots, name=a.lab)  # attached, not created: the parent owns it
    res = _run(by_name(a.scenario), a.seed, a.robots, a.tasks, Path(a.workdir),
               Windows(**json.loads(a.windows)), lab)
    Path(a.out).write_text(json.dumps(asdict(res)))
    return 0


# --- a campaign and its table ----------------------------------------------------------------


def campaign(scenarios: Iterable[Scenario], runs: int, seed: int, robots: int, tasks: int, keep: Path | None,
             windows: Windows = Windows(), on_run: Callable[[RunResult], None] = lambda r: None) -> list[RunResult]:
    """``runs`` runs of each scenario, run i seeded ``seed + i``."""
    results = []
    for sc in scenarios:
        for i in range(runs):
            res = run_one(sc, seed + i, robots, tasks, keep, windows)
            results.append(res)
            on_run(res)
    return results


def _pct(values: list[float], q: float) -> str:
    return f"{np.percentile(values, q):.2f}" if values else "-"


@dataclass
class Summary:
    scenario: str
    runs: int
    failed: int
    skipped: int
    violations: dict[str, int]  # kind -> runs showing it (count of offending jobs summed, in brackets)
    jobs: dict[str, int]
    recovery_p50: str
    recovery_p99: str
    never_recovered: int
    allocate_p50: str
    first_p50: str
    skip_reason: str = ""


def summarize(results: list[RunResult]) -> list[Summary]:
    out = []
    names = list(dict.fromkeys(r.scenario for r in results))
    for name in names:
        rs = [r for r in results if r.scenario == name]
        ran = [r for r in rs if r.skipped is None]
        kinds: Counter[str] = Counter()
        jobs: Counter[str] = Counter()
        for r in ran:
            for k, n in r.violations.items():
                kinds[k] += 1
                jobs[k] += n
        rec = [r.recovery_s for r in ran if r.recovery_s is not None]
        first = [r.first_recovery_s for r in ran if r.first_recovery_s is not None]
        alloc = [r.allocate_s for r in ran if r.allocate_s is not None]
        faulted = by_name(name).faults if name in {s.name for s in _all()} else ()
        out.append(Summary(name, len(ran), sum(not r.ok for r in ran), len(rs) - len(ran), dict(kinds), dict(jobs),
                           _pct(rec, 50), _pct(rec, 99),
                           sum(1 for r in ran if r.recovery_s is None) if faulted else 0,
                           _pct(alloc, 50), _pct(first, 50), next((r.skipped or "" for r in rs if r.skipped), "")))
    return out


def _all() -> tuple[Scenario, ...]:
    from tendernet.agent.chaos.scenarios import SCENARIOS

    return SCENARIOS


if __name__ == "__main__":
    sys.exit(_worker(sys.argv[1:]))
