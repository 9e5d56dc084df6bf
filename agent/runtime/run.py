"""``tendernet run``: negotiate over Zenoh, then execute in the twin, then report.

Starts the twin (``tendernet world``) and one agent per robot as separate processes,
submits the instance's waves as orders (a ``completed`` wave waits until the previous
one is done in the twin, an ``allocated`` one until it is allocated), waits until every
job is done, and reads the simulated completion times from the twin's ground-truth
event log.  Each robot's time is checked against its lower bound: path length over its
speed limit plus its arm dwell.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from tendernet.agent.runtime.negotiate import (
    Fleet,
    NegotiationError,
    Observer,
    allocate_wave,
    fleet_for,
    free_ports,
    holders,
    jobs_of,
    plan_from_contracts,
)
from tendernet.protocol import keys
from tendernet.protocol.fleet import FleetConfig, TimingSettings, TwinSettings, dump_fleet
from tendernet.protocol.instance import Instance, Plan
from tendernet.protocol.messages import Contracts, Order
from tendernet.protocol.twinlog import TwinEvent, TwinRecord, read_events, read_record


@dataclass
class RunReport:
    plan: Plan
    completion_s: dict[str, float]  # each robot's last completion, simulated s after execution began
    lower_bound_s: dict[str, float]  # path length / speed limit + dwell, from the twin's log
    overall_s: float
    contacts: int
    events: int
    driven_m: dict[str, float]  # what each robot actually drove in the twin (its trail)

    def as_dict(self) -> dict:
        import msgspec

        margin = {r: (self.completion_s[r] / b - 1.0) if b > 0 else 0.0 for r, b in self.lower_bound_s.items()
                  if r in self.completion_s}
        return {**msgspec.structs.asdict(self.plan),
                "simulated": {"completion_s": self.completion_s, "overall_s": self.overall_s,
                              "lower_bound_s": self.lower_bound_s, "margin_over_bound": margin,
                              "robot_contacts": self.contacts, "events": self.events, "driven_m": self.driven_m}}


def run_fleet_config(inst: Instance, layout: str, speedup: float, name: str) -> FleetConfig:
    ports = free_ports(len(inst.robots) + 1)
    base = fleet_for(inst, name, ports[:-1], TimingSettings(bid_deadline_s=0.5, confirm_deadline_s=0.3,
                                                             award_retries=4))
    twin = TwinSettings(listen=f"tcp/127.0.0.1:{ports[-1]}", layout=layout, speedup=speedup)
    return FleetConfig(name=base.name, robots=base.robots, metric=base.metric, zenoh=base.zenoh,
                       timing=base.timing, credit=base.credit, twin=twin)


def _all_done(contracts: dict[str, Contracts], order_id: str, expected: set[str]) -> bool:
    done = {h.job.job_id for c in contracts.values() for h in c.contracts if h.order_id == order_id and h.done}
    return expected <= done


def _lower_bounds(events: list[TwinEvent], config: FleetConfig) -> tuple[dict[str, float], dict[str, float], int]:
    speed = {r.id: (r.speed, r.speed_loaded or r.speed * 2.0 / 3.0) for r in config.robots}
    bound: dict[str, float] = {}
    last: dict[str, float] = {}
    contacts = 0
    loaded: dict[str, bool] = {}
    t0 = min((e.t for e in events if e.kind == "goto"), default=0.0)  # execution begins
    pending: dict[tuple[str, str], float] = {}  # a command's share of the bound, counted once it finished
    for e in events:
        rid, key = e.robot, (e.robot, e.cmd_id)
        if e.kind == "contact":
            contacts += 1
        elif e.kind == "goto":
            pending[key] = e.length_m / (speed[rid][1] if loaded.get(rid) else speed[rid][0])
        elif e.kind in ("pick", "place"):
            pending[key] = e.dwell_s
            loaded[rid] = e.kind == "pick"
        elif e.kind in ("arrived", "done"):
            bound[rid] = bound.get(rid, 0.0) + pending.pop(key, 0.0)
            last[rid] = e.t - t0
    return last, bound, contacts


def run_instance(inst: Instance, layout: str = "open", speedup: float = 20.0, drop: float = 0.0, seed: int = 0,
                 timeout_s: float = 300.0, workdir: Path | None = None, say=lambda m: None) -> RunReport:
    with contextlib.ExitStack() as stack:
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="tendernet-run-")))
        config = run_fleet_config(inst, layout, speedup, f"run{os.getpid()}")
        path = dump_fleet(config, workdir / "fleet.json")
        events_path, record_path = workdir / "events.jsonl", workdir / "record.json"
        twin_log = open(workdir / "twin.log", "ab")  # noqa: SIM115 - handed to the child
        twin = subprocess.Popen([sys.executable, "-m", "tendernet.agent", "world", "--config", str(path), "--events",
                                 str(events_path), "--record", str(record_path)],
                                stdout=twin_log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
        twin_log.close()

        def stop_twin() -> None:
            if twin.poll() is None:
                twin.terminate()
                try:
                    twin.wait(timeout=15)
                except subprocess.TimeoutExpired:
                    twin.kill()
                    twin.wait(timeout=5)

        stack.callback(stop_twin)
        fleet = Fleet(config, workdir, drop=drop, seed=seed)
        stack.callback(fleet.stop)
        fleet.start()
        obs = stack.enter_context(Observer(config))
        obs.wait_for({r.id for r in inst.robots}, timeout_s=30.0, fleet=fleet)
        deadline = time.monotonic() + 30.0
        while not obs.bus.live_tokens(keys.twin_alive(config.name)):
            if twin.poll() is not None or time.monotonic() > deadline:
                raise NegotiationError(f"the twin did not come up (see {workdir / 'twin.log'})")
            time.sleep(0.1)
        time.sleep(1.0)
        contracts: dict[str, Contracts] = {}
        orders: list[tuple[str, set[str]]] = []
        for wave in sorted({t.wave for t in inst.tasks}):
            jobs = jobs_of(inst, wave)
            order = Order(sender="feeder", msg_id=obs.next_id(), order_id=f"wave{wave}", jobs=jobs)
            expected = {j.job_id for j in jobs if any(all(r.capabilities.get(k, 0) >= v
                                                          for k, v in j.requires.items()) for r in inst.robots)}
            contracts = allocate_wave(obs, order, expected, timeout_s, fleet)
            orders.append((order.order_id, expected))
            say(f"wave {wave}: {len(jobs)} jobs allocated")
            if inst.waves_after == "completed":
                contracts = _wait_done(obs, orders[-1:], timeout_s, fleet, twin)
                say(f"wave {wave}: done in the twin")
        contracts = _wait_done(obs, orders, timeout_s, fleet, twin)
        plan = plan_from_contracts(inst, contracts, "runtime-aga-cnp+twin", seed, 0.0)
        fleet.stop()
        stop_twin()
        events = read_events(events_path)
        last, bound, contacts = _lower_bounds(events, config)
        completion = {r.id: round(last.get(r.id, 0.0), 3) for r in inst.robots}
        driven = {r: round(v, 3) for r, v in robot_path_lengths(read_record(record_path)).items()}
        return RunReport(plan, completion, {r: round(v, 3) for r, v in bound.items()},
                         max(completion.values(), default=0.0), contacts, len(events), driven)


def _wait_done(obs: Observer, orders: list[tuple[str, set[str]]], timeout_s: float, fleet: Fleet,
               twin: subprocess.Popen) -> dict[str, Contracts]:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if fleet.dead() or twin.poll() is not None:
            raise NegotiationError(f"a process died: agents {fleet.dead()}, twin {twin.poll()}")
        contracts = obs.contracts()
        if all(_all_done(contracts, oid, exp) for oid, exp in orders):
            for oid, exp in orders:
                held = holders(contracts, oid)
                if any(len(held.get(j, [])) != 1 for j in exp):
                    break
            else:
                return contracts
        time.sleep(0.2)
    raise NegotiationError(f"not every job done in the twin after {timeout_s:.0f}s")


def robot_path_lengths(record: TwinRecord) -> dict[str, float]:
    """Distance each robot actually drove, from a twin record's trails."""
    out = {}
    for rid, trail in record.trails.items():
        pts = np.array([[x, y] for _, x, y in trail]) if trail else np.zeros((0, 2))
        out[rid] = float(np.sqrt((np.diff(pts, axis=0) ** 2).sum(axis=1)).sum()) if len(pts) > 1 else 0.0
    return out
