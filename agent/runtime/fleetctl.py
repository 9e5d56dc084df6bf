"""Operating a running fleet: ``up``, ``order``, ``status``, ``logs``.

``up`` starts one OS process per robot of a fleet file (each with its own log file),
reports any that dies, restarts nothing silently, and on Ctrl-C (or SIGTERM) stops them
all cleanly.  The other commands join the fleet's mesh as a peer, do their job and leave.
"""

from __future__ import annotations

import signal
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path

from tendernet.agent.runtime.negotiate import Fleet, Observer, allocate_wave, holders, jobs_of
from tendernet.protocol.fleet import FleetConfig, dump_fleet, load_fleet
from tendernet.protocol.instance import Instance
from tendernet.protocol.messages import Contracts, Order, OrderState, WireError, decode


def state_dir(fleet: str) -> Path:
    return Path(".tendernet") / fleet


def resolve_fleet(fleet: str | None, config: Path | None) -> FleetConfig:
    """The fleet file given, or the one ``tendernet up`` left for fleet ``fleet``."""
    if config is None:
        if fleet is None:
            raise ValueError("give --fleet NAME (of a fleet started with `tendernet up`) or --config FILE")
        config = state_dir(fleet) / "fleet.json"
        if not config.exists():
            raise ValueError(f"no running fleet {fleet!r} known here ({config} missing); pass --config FILE")
    cfg = load_fleet(config)
    if fleet is not None and cfg.name != fleet:
        raise ValueError(f"the fleet file is for fleet {cfg.name!r}, not {fleet!r}")
    return cfg


def run_up(config: FleetConfig, config_path: Path, logdir: Path, say: Callable[[str], None],
           orders: Instance | None = None, drop: float = 0.0, seed: int = 0,
           stop: threading.Event | None = None, max_s: float | None = None, fresh: bool = False) -> int:
    """Start the fleet and watch it; returns the exit status (1 if an agent died).

    Agents resume the contracts their journals hold; ``fresh`` deletes the journals first.
    """
    logdir.mkdir(parents=True, exist_ok=True)
    if fresh:
        for journal in logdir.glob("*.journal.json"):
            journal.unlink()
    dump_fleet(config, state_dir(config.name) / "fleet.json")  # for status / order / logs
    fleet = Fleet(config, logdir, drop=drop, seed=seed)
    stop = stop or threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    status = 0
    try:
        for k, r in enumerate(config.robots):
            proc = fleet.start_one(r.id, config_path, k)
            say(f"started {r.id} (pid {proc.pid}), log {logdir / (r.id + '.log')}")
        with Observer(config) as obs:
            obs.wait_for({r.id for r in config.robots}, timeout_s=30.0, fleet=fleet)
            say(f"fleet {config.name}: {len(config.robots)} robots live")
            if orders is not None:
                for wave in sorted({t.wave for t in orders.tasks}):
                    jobs = jobs_of(orders, wave)
                    order = Order(sender="feeder", msg_id=obs.next_id(), order_id=f"{orders.name}-w{wave}", jobs=jobs)
                    allocate_wave(obs, order, {j.job_id for j in jobs}, 120.0, fleet)
                    say(f"order {order.order_id}: {len(jobs)} jobs allocated")
            reported: set[str] = set()
            t0 = time.monotonic()
            while not stop.is_set() and (max_s is None or time.monotonic() - t0 < max_s):
                for robot, code in fleet.dead().items():
                    if robot not in reported:
                        reported.add(robot)
                        status = 1
                        say(f"agent {robot} exited with status {code} (not restarted; see its log)")
                stop.wait(0.5)
    finally:
        say("stopping the fleet")
        fleet.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status


def submit_orders(config: FleetConfig, inst: Instance, order_id: str, wait_s: float,
                  say: Callable[[str], None]) -> dict[str, list[str]]:
    """Submit an instance's tasks (one order per wave); wait until each is allocated."""
    with Observer(config) as obs:
        live = obs.live()
        if not live:
            raise RuntimeError(f"no robot of fleet {config.name!r} is live")
        held: dict[str, list[str]] = {}  # "order/job" -> robots
        for wave in sorted({t.wave for t in inst.tasks}):
            jobs = jobs_of(inst, wave)
            oid = order_id if wave == 0 else f"{order_id}-w{wave}"
            order = Order(sender="feeder", msg_id=obs.next_id(), order_id=oid, jobs=jobs)
            if wait_s <= 0:
                obs.submit(order)
                say(f"order {oid}: {len(jobs)} jobs submitted")
                continue
            contracts = allocate_wave(obs, order, {j.job_id for j in jobs}, wait_s)
            held.update({f"{oid}/{job}": robots for job, robots in holders(contracts, oid).items()})
            say(f"order {oid}: {len(jobs)} jobs allocated")
        return held


def fleet_status(config: FleetConfig, listen_s: float = 1.5) -> tuple[dict[str, Contracts], list[OrderState]]:
    """What every live robot holds, and the open tenders' last published state."""
    with Observer(config) as obs:
        states: dict[str, OrderState] = {}
        deadline = time.monotonic() + listen_s  # tenderers repeat their state every second
        while time.monotonic() < deadline:
            try:
                event = obs.bus.events.get(timeout=0.1)
            except Exception:  # queue.Empty
                continue
            try:
                msg = decode(event.payload)
            except WireError:
                continue
            if isinstance(msg, OrderState):
                states[msg.order_id] = msg
        return obs.contracts(), sorted(states.values(), key=lambda s: s.order_id)


def follow_logs(logdir: Path, follow: bool, stop: threading.Event | None = None,
                poll_s: float = 0.3) -> Iterator[str]:
    """Lines of every ``*.log`` in ``logdir``, prefixed by file; with ``follow``, new ones as they come."""
    files = sorted(logdir.glob("*.log"))
    if not files:
        raise FileNotFoundError(f"no log files in {logdir}")
    handles = {f: f.open("r", errors="replace") for f in files}
    try:
        while True:
            got = False
            for f, h in handles.items():
                for line in h:
                    got = True
                    yield f"{f.stem}: {line.rstrip()}"
            if not follow or (stop is not None and stop.is_set()):
                return
            if not got:
                time.sleep(poll_s)
    finally:
        for h in handles.values():
            h.close()
