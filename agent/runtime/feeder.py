"""The one order feeder: a peer that submits orders to a fleet and watches them through.

:class:`FleetClient` is a Zenoh peer with no listen endpoint that dials every robot of
a fleet file (and its twin).  It is what ``negotiate``, ``run``, ``up --orders``,
``order`` and ``bench-fleet`` all use, so the rules live here once:

* **readiness is a condition**: :meth:`FleetClient.wait_ready` waits until the feeder
  sees every robot's token *and* every robot's latest capability announcement says it
  sees every robot's token (``Capabilities.sees``).  Only then is the first order
  sent, so every peer elects the same tenderer (elections are fixed at first sight);
* **the wave loop** (:meth:`FleetClient.submit_waves`): for each wave of an instance,
  build the :class:`Order` from its jobs, submit it, resend until it is taken, and wait
  for the wave's condition (allocated and settled, or done in the twin);
* **the unassignable rule**: a job that no robot of the fleet is capable of (formula
  (4), :mod:`tendernet.agent.planning.capability`) is never waited for; it is
  reported as unassignable in the wave's :class:`Wave` record.
"""

from __future__ import annotations

import os
import queue
import time
from collections.abc import Callable, Collection, Iterable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import msgspec

from tendernet.agent.planner import problem_from_instance, to_plan
from tendernet.agent.planning.capability import capable_one
from tendernet.agent.runtime.procs import POLL_S, NegotiationError, Supervisor, wait_until
from tendernet.protocol import keys, security
from tendernet.protocol.bus import Bus, peer_config
from tendernet.protocol.fleet import FleetConfig
from tendernet.protocol.instance import Instance, Plan, Task
from tendernet.protocol.messages import (
    Capabilities,
    Contracts,
    JobSpec,
    Order,
    OrderState,
    WireError,
    decode,
    encode,
)
from tendernet.protocol.replay import Sequencer

ORDER_RESEND_S = 1.0  # an order is repeated this often until taken (a dropped order is not lost)
CONTRACTS_POLL_S = 0.1  # how often the robots' contract lists are pulled while waiting
QUERY_TIMEOUT_S = 1.0  # a contracts query waits this long for the last live robot's answer
READY_TIMEOUT_S = 30.0  # ZENOH.md: all tokens seen by all takes 1-3 s for 10-30 peers on loopback

Until = Literal["submitted", "allocated", "done"]


def holders(contracts: Mapping[str, Contracts], order_id: str | None = None) -> dict[str, list[str]]:
    """job -> robots holding it, for one order (job ids are unique within an order only)."""
    out: dict[str, list[str]] = {}
    for robot, c in contracts.items():
        for h in c.contracts:
            if order_id is None or h.order_id == order_id:
                out.setdefault(h.job.job_id, []).append(robot)
    return out


def merged_contracts(by_order: Mapping[str, Mapping[str, Contracts]]) -> dict[str, Contracts]:
    """Per robot, each order's contracts from the answers taken when that order was through.

    The other fields (credit, list state) come from the latest answer: ``by_order`` is in
    the order the orders went through.
    """
    out: dict[str, Contracts] = {}
    for oid, answers in by_order.items():
        for robot, c in answers.items():
            mine = [h for h in c.contracts if h.order_id == oid]
            prev = out.get(robot)
            kept = [h for h in prev.contracts if h.order_id != oid] if prev is not None else []
            out[robot] = msgspec.structs.replace(c, contracts=[*kept, *mine])
    return out


def job_spec(t: Task) -> JobSpec:
    """A planning task as the job that travels in an order."""
    return JobSpec(job_id=t.id, kind=t.kind, at=t.at, requires=dict(t.requires), service_s=t.service_s,
                   pieces=t.pieces, stops=list(t.stops))


def jobs_of(inst: Instance, wave: int) -> list[JobSpec]:
    """The jobs of one wave of an instance, as they go on the wire."""
    return [job_spec(t) for t in inst.tasks if t.wave == wave]


def waves_of(inst: Instance) -> list[int]:
    return sorted({t.wave for t in inst.tasks})


def unassignable_jobs(config: FleetConfig, jobs: list[JobSpec]) -> list[str]:
    """The jobs no robot of the fleet is capable of (formula (4)), in order."""
    return [j.job_id for j in jobs if not any(capable_one(r.capabilities, j.requires) for r in config.robots)]


def plan_from_contracts(inst: Instance, contracts: Mapping[str, Contracts], method: str, seed: int,
                        wall_s: float, order_ids: Collection[str] | None = None) -> Plan:
    """The plan the robots' contract lists describe (of ``order_ids`` only, if given).

    Contracts for jobs the instance does not have (another order's, a journal's) are
    left out, not an error.
    """
    problem = problem_from_instance(inst)
    index = {tid: j for j, tid in enumerate(problem.task_ids)}
    routes = []
    for rid in problem.robot_ids:
        held = contracts.get(rid)
        jobs = [h.job.job_id for h in held.contracts if order_ids is None or h.order_id in order_ids] if held else []
        routes.append([problem.node(index[j]) for j in jobs if j in index])
    assigned = {problem.task_of(n) for r in routes for n in r}
    unassigned = [j for j in range(problem.n_tasks) if j not in assigned]
    return to_plan(problem, inst, routes, unassigned, method, seed, wall_s)


@dataclass
class Wave:
    """One wave as submitted: its order, the jobs waited for, the ones nobody can do."""

    wave: int
    order: Order
    expected: set[str]  # jobs some robot of the fleet is capable of: waited for
    unassignable: list[str]  # jobs no robot of the fleet is capable of (formula (4)): not waited for
    contracts: dict[str, Contracts] = field(default_factory=dict)  # every robot's list when the wave was through

    def describe(self, what: str = "allocated") -> str:
        """``order o1: 24 jobs allocated`` (+ the unassignable ones, named)."""
        text = f"order {self.order.order_id}: {len(self.expected)} jobs {what}"
        if self.unassignable:
            names = ", ".join(self.unassignable[:8]) + (", ..." if len(self.unassignable) > 8 else "")
            text += f"; {len(self.unassignable)} unassignable (no robot of the fleet is capable): {names}"
        return text


class FleetClient:
    """A peer that submits orders to a fleet and reads what the robots hold; a context manager.

    ``supervisor``: when the feeder started the fleet's processes itself, every wait
    fails at once (naming the child and its log) if one of them dies.  ``identity``: who
    it is in a secured fleet (one of the ``[tls]`` clients, default the first; it is
    then also the ``sender`` of its messages, the name its certificate may speak as).
    """

    def __init__(self, config: FleetConfig, supervisor: Supervisor | None = None, sender: str = "feeder",
                 identity: str | None = None) -> None:
        self.config = config
        self.supervisor = supervisor
        if identity is not None or config.tls is not None:
            sender = security.check_principal(config, identity or security.default_client(config))
        self.sender = sender
        dial = [r.listen for r in config.robots] + ([config.twin.listen] if config.twin.listen else [])
        self.bus = Bus(peer_config([], dial + config.zenoh.connect, config.zenoh.lease_ms, config.zenoh.config_file,
                                   security.zenoh_security(config, sender)))
        self._n = 0
        # this process among the principal's (its messages' replay window is per process:
        # protocol/replay.py): the pid, and the start, for feeders on different hosts
        self._process = f"{os.getpid()}-{time.time_ns() // 1_000_000 % 10**9}"
        self._sequencer = Sequencer()
        self.states: dict[str, OrderState] = {}  # order -> its tenderer's latest state
        self.caps: dict[str, Capabilities] = {}  # robot -> its latest announcement

    def __enter__(self) -> FleetClient:
        self.bus.__enter__()
        try:
            self.bus.subscribe(keys.news_all(self.config.name))
            self.bus.subscribe(keys.caps_all(self.config.name))
            self.bus.watch_liveliness(keys.alive_all(self.config.name))  # to forget a leaver's announcement
        except BaseException:
            self.bus.close()
            raise
        return self

    def __exit__(self, *exc: object) -> None:
        self.bus.close()

    # --- what arrives -------------------------------------------------------------------

    def pump(self, timeout_s: float = 0.0) -> None:
        """Take what arrived off the queue (waiting up to ``timeout_s`` for the first)."""
        block = timeout_s > 0
        while True:
            try:
                event = self.bus.events.get(timeout=timeout_s) if block else self.bus.events.get_nowait()
            except queue.Empty:
                return
            block = False
            if event.kind == "gone":  # its announcement is stale now; a restarted robot sends a new one
                robot = keys.robot_of(event.key)
                if robot is not None:
                    self.caps.pop(robot, None)
                continue
            if event.kind != "msg":
                continue
            try:
                msg = decode(event.payload)
            except WireError:
                continue
            if keys.sender_of(event.key) != msg.sender:
                continue  # claims more than its key: not what that robot said
            if isinstance(msg, OrderState):
                self.states[msg.order_id] = msg
            elif isinstance(msg, Capabilities):
                self.caps[msg.robot] = msg

    def settled(self, order_id: str) -> bool:
        self.pump()
        state = self.states.get(order_id)
        return state is not None and state.settled

    def agrees_with_state(self, order_id: str, contracts: Mapping[str, Contracts]) -> bool:
        """Whether the robots' answers agree with the tenderer's state: each job held by the
        robot it assigns it to, and each robot's jobs of the order in the order the state
        planned (``OrderState.planned``; the executing head aside).  Robots reorder on that
        state, and a robot's answer lags its last confirmation by up to a step, so answers
        read just as the state said settled may be one change behind (a transfer's new
        holder not showing the job yet, its old one still holding it)."""
        state = self.states.get(order_id)
        if state is None:
            return True
        held = holders(contracts, order_id)
        if any(held.get(job, []) != [robot] for job, robot in state.assigned.items()):
            return False
        for robot, planned in state.planned.items():
            answer = contracts.get(robot)
            if answer is None:
                continue
            open_list = [h.job.job_id for h in answer.contracts if not h.done][answer.executing:]
            mine, named = set(open_list), set(planned)
            if [j for j in open_list if j in named] != [j for j in planned if j in mine]:
                return False
        return True

    def live(self) -> set[str]:
        """The robots whose liveliness token this peer sees (only the fleet file's robots are robots:
        a token under another name, a client's, is none)."""
        listed = {r.id for r in self.config.robots}
        robots = set()
        for key in self.bus.live_tokens(keys.alive_all(self.config.name)):
            robot = keys.robot_of(key)
            if robot and robot in listed:
                robots.add(robot)
        return robots

    def twin_live(self) -> bool:
        return bool(self.bus.live_tokens(keys.twin_alive(self.config.name)))

    def contracts(self) -> dict[str, Contracts]:
        """robot -> its contract list, from the contracts queryable of every live robot."""
        live = self.live()
        out: dict[str, Contracts] = {}
        for key, raw in self.bus.query(keys.contracts_all(self.config.name), timeout_s=QUERY_TIMEOUT_S):
            try:
                msg = decode(raw)
            except WireError:
                continue
            if isinstance(msg, Contracts) and msg.robot in live and keys.sender_of(key) == msg.robot == msg.sender:
                out[msg.robot] = msg
        return out

    # --- waiting ------------------------------------------------------------------------

    def _check(self) -> None:
        if self.supervisor is not None:
            self.supervisor.check()

    def _wait(self, condition: Callable[[], bool], timeout_s: float, what: Callable[[], str],
              poll_s: float = POLL_S) -> None:
        wait_until(condition, timeout_s, what, check=self._check, idle=lambda: self.pump(poll_s))

    def ready(self, robots: set[str]) -> bool:
        """Every robot's token is seen here, and each one's latest announcement sees them all."""
        self.pump()
        return robots <= self.live() and all(r in self.caps and robots <= set(self.caps[r].sees) for r in robots)

    def wait_ready(self, robots: Iterable[str] | None = None, timeout_s: float = READY_TIMEOUT_S,
                   twin: bool = False) -> None:
        """Wait until every peer sees every robot's token (and the twin's, with ``twin``).

        ``robots``: default, every robot of the fleet file.
        """
        want = set(robots) if robots is not None else {r.id for r in self.config.robots}

        def what() -> str:
            live = self.live()
            if not want <= live:
                return f"robots not live: {', '.join(sorted(want - live))}"
            blind = {r: sorted(want - set(self.caps[r].sees)) if r in self.caps else ["(no announcement)"]
                     for r in sorted(want)}
            lacking = "; ".join(f"{r} misses {', '.join(m)}" for r, m in blind.items() if m)
            if lacking:
                return f"robots do not see each other yet ({lacking})"
            return "the twin is not live"

        self._wait(lambda: self.ready(want) and (not twin or self.twin_live()), timeout_s, what)

    def next_id(self) -> str:
        self._n += 1
        return f"{self.sender}.{self._process}.{self._n}"

    def order(self, order_id: str, jobs: list[JobSpec]) -> Order:
        return Order(sender=self.sender, msg_id=self.next_id(), order_id=order_id, jobs=jobs)

    def submit(self, order: Order) -> None:
        self.bus.put(keys.order(self.config.name, self.sender, order.order_id), encode(self._sequencer.stamp(order)))

    def wait_allocated(self, order: Order, timeout_s: float, expected: Collection[str] | None = None,
                       settled: bool = True, resend_s: float = ORDER_RESEND_S) -> dict[str, Contracts]:
        """Submit ``order`` (again every ``resend_s``) until each expected job has exactly one
        holder and (with ``settled``) its tenderer says the plan is settled (improvement done).

        ``expected``: default, the order's jobs some robot of the fleet is capable of.
        """
        if expected is None:
            expected = {j.job_id for j in order.jobs} - set(unassignable_jobs(self.config, order.jobs))
        deadline = time.monotonic() + timeout_s
        next_send = 0.0
        while time.monotonic() < deadline:
            self._check()
            now = time.monotonic()
            if now >= next_send:
                self.submit(order)
                next_send = now + resend_s
            contracts = self.contracts()
            held = holders(contracts, order.order_id)
            if all(len(held.get(j, [])) == 1 for j in expected) and (not settled or (
                    self.settled(order.order_id) and self.agrees_with_state(order.order_id, contracts))):
                return contracts
            self.pump(CONTRACTS_POLL_S)
        held = holders(self.contracts(), order.order_id)
        missing = sorted(j for j in expected if len(held.get(j, [])) != 1)
        if not missing:
            raise NegotiationError(f"order {order.order_id}: allocated, but its tenderer never said settled "
                                   f"within {timeout_s:.0f}s")
        detail = ", ".join(f"{j} held by {'+'.join(held.get(j, [])) or 'nobody'}" for j in missing[:8])
        raise NegotiationError(f"order {order.order_id}: not allocated after {timeout_s:.0f}s ({detail})")

    def wait_done(self, orders: Mapping[str, Collection[str]], timeout_s: float) -> dict[str, Contracts]:
        """Wait until every expected job of every order (order -> jobs) is done, each held by one robot.

        An order is checked off once it is through, and its contracts are kept as they were
        then: every peer forgets an order a minute after it is done (``FINISHED_RETENTION_S``
        in the agent), so orders that finish far apart are never all in one answer.
        """
        through_at: dict[str, dict[str, Contracts]] = {}  # order -> the robots' answers when it was through

        def through() -> bool:
            contracts = self.contracts()
            for oid, expected in orders.items():
                if oid in through_at:
                    continue
                held = holders(contracts, oid)
                done = {h.job.job_id for c in contracts.values() for h in c.contracts if h.order_id == oid and h.done}
                if set(expected) <= done and all(len(held.get(j, [])) == 1 for j in expected):
                    through_at[oid] = contracts
            return len(through_at) == len(orders)

        def what() -> str:
            contracts = self.contracts()
            left = sorted(f"{oid}/{j}" for oid, expected in orders.items() if oid not in through_at for j in expected
                          if j not in {h.job.job_id for c in contracts.values() for h in c.contracts
                                       if h.order_id == oid and h.done})
            return f"not every job done ({len(left)} left: {', '.join(left[:8])})"

        self._wait(through, timeout_s, what, poll_s=CONTRACTS_POLL_S)
        return merged_contracts(through_at)

    # --- the wave loop ------------------------------------------------------------------

    def submit_waves(self, inst: Instance, order_id_for_wave: Callable[[int], str] = lambda w: f"wave{w}",
                     timeout_s: float = 120.0, until: Until = "allocated", settled: bool = True,
                     on_wave: Callable[[Wave], None] = lambda w: None) -> list[Wave]:
        """THE wave loop: each wave of ``inst`` as one order, the next only once ``until`` holds.

        ``until``: ``"submitted"`` (sent once, no wait), ``"allocated"`` (every job some
        robot can do has exactly one holder, and with ``settled`` the tenderer says so) or
        ``"done"`` (allocated, then executed).  ``on_wave`` is called after each wave.
        """
        out = []
        for w in waves_of(inst):
            jobs = jobs_of(inst, w)
            order = self.order(order_id_for_wave(w), jobs)
            unassignable = unassignable_jobs(self.config, jobs)
            wave = Wave(w, order, {j.job_id for j in jobs} - set(unassignable), unassignable)
            if until == "submitted":
                self.submit(order)
            else:
                wave.contracts = self.wait_allocated(order, timeout_s, wave.expected, settled=settled)
                if until == "done":
                    wave.contracts = self.wait_done({order.order_id: wave.expected}, timeout_s)
            out.append(wave)
            on_wave(wave)
        return out
