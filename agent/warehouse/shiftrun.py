"""``tendernet run ORDERS.jsonl``: a whole warehouse shift, one-shot (an application over the runtime).

Starts the twin and one agent per robot of the fleet file (real processes, on free
loopback ports, so a fleet started with ``up`` from the same file is not disturbed),
turns the customer orders into pick-by-order jobs (agent/warehouse/jobs.py) on the
layout's classified storage, feeds each order when the twin's clock passes its arrival
time (both with agent/runtime/shift.py, which ``tendernet order`` uses on a running fleet
too), waits until every job is done, stops everything and reads the twin's ground-truth
event log into a :class:`~tendernet.agent.runtime.shift.ShiftReport`.

A job is counted done the first time a robot's contracts answer says so (robots forget
finished orders after a retention period, so the wait accumulates what it has seen).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import msgspec

from tendernet.agent.runtime.feeder import ORDER_RESEND_S, FleetClient
from tendernet.agent.runtime.procs import Fleet, NegotiationError, free_ports
from tendernet.agent.runtime.run import robot_path_lengths
from tendernet.agent.runtime.shift import OrderFeed, ShiftReport, TwinClock, shift_jobs, shift_report
from tendernet.protocol.fleet import FleetConfig
from tendernet.protocol.orders import Order as CustomerOrder
from tendernet.protocol.twinlog import read_events, read_record

POLL_S = 0.5  # how often the robots' contracts are read while the shift runs


@dataclass
class ShiftRun:
    report: ShiftReport
    lower_bound_s: float  # (arm dwell + internal routes at the loaded speed) / robots: none finishes sooner
    driven_m: dict[str, float]
    jobs: int
    split: int  # orders cut into more than one job (payload, tote)
    wall_s: float
    workdir: Path | None  # the kept folder (events.jsonl, record.json, logs), if kept
    # with a battery (the twin's ground truth): fractions of a full charge drawn, the lowest
    # state of charge reached, completed charges, per robot
    energy_used: dict[str, float] | None = None
    soc_min: dict[str, float] | None = None
    charges: dict[str, int] | None = None
    unassignable: list[str] = field(default_factory=list)  # jobs no robot could do (reported, not waited for)

    def as_dict(self) -> dict:
        out = self.report.as_dict()
        ratio = self.report.completion_s / self.lower_bound_s if self.lower_bound_s > 0 else None
        out.update(lower_bound_s=self.lower_bound_s, ratio_to_bound=ratio, driven_m=self.driven_m,
                   driven_total_m=sum(self.driven_m.values()), jobs=self.jobs, orders_split=self.split,
                   wall_s=self.wall_s, unassignable=self.unassignable)
        if self.energy_used is not None:
            out.update(energy_used=self.energy_used, energy_total=round(sum(self.energy_used.values()), 6),
                       soc_min=self.soc_min, charges=self.charges)
        return out


def shift_fleet(config: FleetConfig, layout: str, speedup: float) -> FleetConfig:
    """The fleet file's robots on free loopback ports, with a twin: a one-shot fleet of its own.

    Plain links: every process runs on this machine, so the fleet file's ``[tls]`` (its
    certificates name the real hosts) does not apply to the one-shot run.
    """
    ports = free_ports(len(config.robots) + 1)
    robots = [msgspec.structs.replace(r, listen=f"tcp/127.0.0.1:{p}") for r, p in zip(config.robots, ports,
                                                                                        strict=False)]
    twin = msgspec.structs.replace(config.twin, listen=f"tcp/127.0.0.1:{ports[-1]}", layout=layout, speedup=speedup)
    zenoh = msgspec.structs.replace(config.zenoh, connect=[])
    return msgspec.structs.replace(config, name=f"{config.name}-run{os.getpid()}", robots=robots, twin=twin,
                                   zenoh=zenoh, tls=None)


def run_shift(orders: list[CustomerOrder], config: FleetConfig, layout: str, speedup: float = 50.0,
              timeout_s: float = 1800.0, workdir: Path | None = None, say: Callable[[str], None] = lambda m: None,
              stations: int = 4) -> ShiftRun:
    t_wall = time.monotonic()
    sj = shift_jobs(orders, config, layout, stations)
    jobs, by_order, job_order, bound = sj.jobs, sj.by_order, sj.job_order, sj.lower_bound_s
    say(f"{len(orders)} orders -> {len(jobs)} jobs, {sum(j.pieces for j in jobs)} pieces; lower bound "
        f"{bound:.0f} simulated s")
    cfg = shift_fleet(config, layout, speedup)
    with contextlib.ExitStack() as stack:
        keep = workdir
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="tendernet-shift-")))
        workdir.mkdir(parents=True, exist_ok=True)
        events_path, record_path = workdir / "events.jsonl", workdir / "record.json"
        fleet = Fleet(cfg, workdir)
        stack.callback(fleet.stop)
        fleet.start_twin(events_path, record_path)
        fleet.start()
        client = stack.enter_context(FleetClient(cfg, supervisor=fleet))
        clock = TwinClock(client.bus, cfg.name)
        client.wait_ready(twin=True)
        say(f"fleet {cfg.name}: {len(cfg.robots)} robots and the twin live ({speedup:g}x)")
        feed = OrderFeed(orders, by_order, lambda oid, js: client.submit(client.order(oid, js)))
        expected = {j.task.id for j in jobs}
        unassignable: set[str] = set()
        done: set[str] = set()
        deadline = time.monotonic() + timeout_s
        next_poll = 0.0
        while len(done) < len(expected):
            if time.monotonic() > deadline:
                left = sorted(expected - done)
                raise NegotiationError(f"shift not finished after {timeout_s:.0f} s: {len(left)} jobs not done "
                                       f"({', '.join(left[:6])})")
            fleet.check()
            now_t = clock.now()
            feed.resend(lambda oid: oid in client.states, time.monotonic(), ORDER_RESEND_S)
            if feed.pump(now_t, time.monotonic()) and now_t is not None:  # nothing is fed before the clock is heard
                say(f"t={now_t - (feed.t0 or 0):7.0f} s: {len(feed.submitted_at)} of {len(orders)} orders fed")
            client.pump(0.05)
            if time.monotonic() >= next_poll:
                next_poll = time.monotonic() + POLL_S
                # a job no robot can do (capability (4), or more than a full charge) is reported
                # by its tenderer, not waited for
                dropped = {j for st in client.states.values() for j in st.unassignable} & expected
                if dropped - unassignable:
                    say(f"unassignable (no robot can do them): {', '.join(sorted(dropped - unassignable))}")
                    unassignable |= dropped
                    expected -= dropped
                before = len(done)
                for c in client.contracts().values():
                    done |= {h.job.job_id for h in c.contracts if h.done} & expected  # job ids are unique
                if len(done) > before:
                    say(f"{len(done)} of {len(expected)} jobs done")
        fleet.stop()  # the twin writes its event log and record as it stops
        events = read_events(events_path)
        record = read_record(record_path)
        driven = {r: round(v, 3) for r, v in robot_path_lengths(record).items()}
        report = shift_report(events, orders, job_order, feed.submitted_at, [r.id for r in cfg.robots])
        run = ShiftRun(report, bound, driven, len(jobs), sum(1 for js in by_order.values() if len(js) > 1),
                       time.monotonic() - t_wall, keep, unassignable=sorted(unassignable))
        if cfg.battery is not None:
            run.energy_used, run.soc_min = dict(record.energy_used), dict(record.soc_min)
            run.charges = {r.id: sum(1 for e in events if e.robot == r.id and e.kind == "charged")
                           for r in cfg.robots}
        return run
