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

import msgspec

from tendernet.agent.runtime.feeder import READY_TIMEOUT_S, FleetClient, Wave, holders
from tendernet.agent.runtime.journal import peek
from tendernet.agent.runtime.procs import Fleet
from tendernet.protocol.fleet import FleetConfig, dump_fleet, load_fleet
from tendernet.protocol.instance import Instance
from tendernet.protocol.messages import Contracts, OrderState

UP_ORDER_TIMEOUT_S = 120.0  # `up --orders`: how long each wave may take to allocate
WATCH_EVERY_S = 0.5  # how often `up` looks for dead agents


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


def with_twin(config: FleetConfig, layout: str | None = None, speedup: float | None = None) -> FleetConfig:
    """The fleet with a digital twin (``up --twin``): its ``[twin]`` endpoint, else a free loopback port.

    ``layout`` / ``speedup`` override the fleet file's.  Robots whose driver is ``auto``
    then drive through the twin (protocol/fleet.py, ``driver_of``).
    """
    from tendernet.agent.runtime.procs import free_ports

    listen = config.twin.listen or f"tcp/127.0.0.1:{free_ports(1)[0]}"
    twin = msgspec.structs.replace(config.twin, listen=listen, layout=layout or config.twin.layout,
                                   speedup=speedup or config.twin.speedup)
    return msgspec.structs.replace(config, twin=twin)


def journaled(logdir: Path) -> list[tuple[Path, int | None, str]]:
    """Each journal in ``logdir`` with what its agent would resume (see journal.peek).

    Read-only: the agent itself sets an unreadable journal aside when it starts.  A journal
    lost between two renames (only its ``.prev`` left) is listed too.
    """
    names = sorted({p.name.removesuffix(".prev") for p in logdir.glob("*.journal.json*")
                    if p.name.endswith((".journal.json", ".journal.json.prev"))})
    return [(logdir / name, *peek(logdir / name, name.removesuffix(".journal.json"))) for name in names]


def run_up(config: FleetConfig, config_path: Path | None, logdir: Path, say: Callable[[str], None],
           orders: Instance | None = None, drop: float = 0.0, seed: int = 0,
           stop: threading.Event | None = None, max_s: float | None = None, fresh: bool = False,
           identity: str | None = None, twin: bool = False) -> int:
    """Start the fleet and watch it; returns the exit status (1 if an agent or the twin died).

    ``twin``: also start the digital twin (``config`` already has its endpoint, see
    :func:`with_twin`); the robots then execute what they hold, and the twin writes its
    ground-truth event log and record (for ``tendernet replay``) into ``logdir`` as it stops.

    Agents resume the contracts their journals hold, and ``up`` says so, one line per
    journal; ``fresh`` deletes the journals first.  ``identity``: the feeder's name in a
    secured fleet (see :class:`FleetClient`).
    """
    logdir.mkdir(parents=True, exist_ok=True)
    if fresh:
        for suffix in ("", ".prev", ".orders", ".orders.prev"):  # contracts, and the orders tendered
            for journal in logdir.glob(f"*.journal.json{suffix}"):
                journal.unlink()
    else:
        for path, n, note in journaled(logdir):
            if n is None:
                say(f"WARNING {path}: {note}; its agent reconciles with the fleet before taking work")
            elif note:
                say(f"WARNING {path}: {note} ({n} contracts; --fresh forgets them)")
            else:
                say(f"resuming {n} contracts from {path} (--fresh forgets them)")
    state_dir(config.name).mkdir(parents=True, exist_ok=True)  # also when the logs live elsewhere
    dump_fleet(config, state_dir(config.name) / "fleet.json")  # for status / order / logs / top
    fleet = Fleet(config, logdir, drop=drop, seed=seed, config_path=config_path)
    stop = stop or threading.Event()
    previous = {sig: signal.signal(sig, lambda *_: stop.set()) for sig in (signal.SIGINT, signal.SIGTERM)}
    status = 0
    try:
        if twin:
            proc = fleet.start_twin(logdir / "twin-events.jsonl", logdir / "twin-record.json")
            say(f"started the twin (pid {proc.pid}, layout {config.twin.layout}, {config.twin.speedup:g}x), "
                f"log {fleet.log_path(fleet.TWIN)}")
        for r in config.robots:
            proc = fleet.start_one(r.id)
            say(f"started {r.id} (pid {proc.pid}), log {fleet.log_path(r.id)}")
        with FleetClient(config, supervisor=fleet, identity=identity) as client:
            client.wait_ready(timeout_s=READY_TIMEOUT_S, twin=twin)
            say(f"fleet {config.name}: {len(config.robots)} robots live" + (", the twin live" if twin else ""))
            if orders is not None:
                client.submit_waves(orders, lambda w: f"{orders.name}-w{w}", UP_ORDER_TIMEOUT_S,
                                    on_wave=lambda wave: say(wave.describe()))
            reported: set[str] = set()
            t0 = time.monotonic()
            while not stop.is_set() and (max_s is None or time.monotonic() - t0 < max_s):
                for robot, code in fleet.dead().items():
                    if robot not in reported:
                        reported.add(robot)
                        status = 1
                        what = "the twin" if robot == fleet.TWIN else f"agent {robot}"
                        say(f"{what} exited with status {code} (not restarted; see its log)")
                stop.wait(WATCH_EVERY_S)
    finally:
        say("stopping the fleet")
        fleet.stop()
        if twin and (logdir / "twin-record.json").exists():
            say(f"the twin's record: {logdir / 'twin-record.json'} (tendernet replay draws it), "
                f"events: {logdir / 'twin-events.jsonl'}")
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    return status


def submit_orders(config: FleetConfig, inst: Instance, order_id: str, wait_s: float,
                  say: Callable[[str], None], identity: str | None = None) -> dict[str, list[str]]:
    """Submit an instance's tasks (one order per wave); wait until each is allocated.

    Jobs no robot of the fleet is capable of are not waited for; they are reported
    through ``say`` as unassignable.
    """
    with FleetClient(config, identity=identity) as client:
        if not client.live():
            raise RuntimeError(f"no robot of fleet {config.name!r} is live")
        held: dict[str, list[str]] = {}  # "order/job" -> robots

        def said(wave: Wave) -> None:
            oid = wave.order.order_id
            held.update({f"{oid}/{job}": robots for job, robots in holders(wave.contracts, oid).items()})
            say(wave.describe("submitted" if wait_s <= 0 else "allocated"))

        client.submit_waves(inst, lambda w: order_id if w == 0 else f"{order_id}-w{w}", wait_s,
                            until="submitted" if wait_s <= 0 else "allocated", on_wave=said)
        return held


FEED_MAX_S = 86_400.0  # `order ORDERS.jsonl`: feeding stops after this many wall seconds whatever is left


def feed_orders(config: FleetConfig, orders: list, say: Callable[[str], None], identity: str | None = None,
                stop: threading.Event | None = None) -> int:
    """``tendernet order ORDERS.jsonl``: feed customer orders to a running fleet at their arrival times.

    Times are the twin's simulated clock when the fleet has a live twin (``up --twin``),
    else wall seconds from the start; orders due together go as one fleet order (one task
    pool).  Returns how many orders were fed.  Their progress is for ``top`` / ``status``.
    """
    from tendernet.agent.runtime.shift import OrderFeed, TwinClock, shift_jobs

    layout = config.twin.layout if config.twin.layout != "open" else "paper-warehouse"
    sj = shift_jobs(orders, config, layout)
    stop = stop or threading.Event()
    with FleetClient(config, identity=identity) as client:
        if not client.live():
            raise RuntimeError(f"no robot of fleet {config.name!r} is live")
        twin = TwinClock(client.bus, config.name)
        t0 = time.monotonic()
        while twin.now() is None and time.monotonic() - t0 < 3.0:  # it ticks several times a second
            client.pump(0.1)
        t0 = time.monotonic()
        use_twin = twin.now() is not None
        say(f"{len(orders)} orders -> {len(sj.jobs)} jobs, fed on the {'twin' if use_twin else 'wall'} clock")

        def submitted(order_id: str, jobs: list) -> None:
            client.submit(client.order(order_id, jobs))
            say(f"fed {order_id}: {len(jobs)} jobs")

        feed = OrderFeed(orders, sj.by_order, submitted)
        # feed, then repeat what no tenderer has taken yet until every order is taken (bounded)
        while (not feed.done or feed.unacknowledged) and not stop.is_set() and time.monotonic() - t0 < FEED_MAX_S:
            wall = time.monotonic()
            feed.resend(lambda oid: oid in client.states, wall)
            feed.pump(twin.now() if use_twin else wall - t0, wall)
            client.pump(0.1)
        return len(feed.submitted_at)


def fleet_status(config: FleetConfig, listen_s: float = 1.5,
                 identity: str | None = None) -> tuple[dict[str, Contracts], list[OrderState]]:
    """What every live robot holds, and the open tenders' last published state."""
    with FleetClient(config, identity=identity) as client:
        deadline = time.monotonic() + listen_s  # tenderers repeat their state every second
        while (left := deadline - time.monotonic()) > 0:
            client.pump(min(left, 0.1))
        return client.contracts(), sorted(client.states.values(), key=lambda s: s.order_id)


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
