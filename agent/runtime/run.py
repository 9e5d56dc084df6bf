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
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tendernet.agent.runtime.feeder import FleetClient, Wave, plan_from_contracts
from tendernet.agent.runtime.negotiate import with_objective
from tendernet.agent.runtime.procs import LOOPBACK_TIMING, Fleet, fleet_for, free_ports
from tendernet.protocol.fleet import FleetConfig, TwinSettings
from tendernet.protocol.instance import Instance, Plan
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


def run_fleet_config(inst: Instance, layout: str, speedup: float, name: str,
                     objective: str | None = None) -> FleetConfig:
    ports = free_ports(len(inst.robots) + 1)
    twin = TwinSettings(listen=f"tcp/127.0.0.1:{ports[-1]}", layout=layout, speedup=speedup)
    return fleet_for(inst, name, ports[:-1], LOOPBACK_TIMING, twin=twin, objective=objective)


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
                 timeout_s: float = 300.0, workdir: Path | None = None, say=lambda m: None,
                 objective: str | None = None) -> RunReport:
    with contextlib.ExitStack() as stack:
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="tendernet-run-")))
        config = run_fleet_config(inst, layout, speedup, f"run{os.getpid()}", objective)
        events_path, record_path = workdir / "events.jsonl", workdir / "record.json"
        fleet = Fleet(config, workdir, drop=drop, seed=seed)
        stack.callback(fleet.stop)
        fleet.start_twin(events_path, record_path)
        fleet.start()
        client = stack.enter_context(FleetClient(config, supervisor=fleet))
        client.wait_ready(twin=True)

        def said(wave: Wave) -> None:
            say(f"wave {wave.wave}: {len(wave.order.jobs)} jobs allocated"
                + (f", {len(wave.unassignable)} unassignable" if wave.unassignable else ""))
            if inst.waves_after == "completed":
                say(f"wave {wave.wave}: done in the twin")

        waves = client.submit_waves(inst, timeout_s=timeout_s,
                                    until="done" if inst.waves_after == "completed" else "allocated", on_wave=said)
        contracts = client.wait_done({w.order.order_id: w.expected for w in waves}, timeout_s)
        plan = plan_from_contracts(inst, contracts, "runtime-aga-cnp+twin", seed, 0.0,
                                   order_ids={w.order.order_id for w in waves})
        plan = with_objective(plan, config.objective)
        fleet.stop()  # the twin writes its event log and record as it stops
        events = read_events(events_path)
        last, bound, contacts = _lower_bounds(events, config)
        completion = {r.id: round(last.get(r.id, 0.0), 3) for r in inst.robots}
        driven = {r: round(v, 3) for r, v in robot_path_lengths(read_record(record_path)).items()}
        return RunReport(plan, completion, {r: round(v, 3) for r, v in bound.items()},
                         max(completion.values(), default=0.0), contacts, len(events), driven)


def robot_path_lengths(record: TwinRecord) -> dict[str, float]:
    """Distance each robot actually drove, from a twin record's trails."""
    out = {}
    for rid, trail in record.trails.items():
        pts = np.array([[x, y] for _, x, y in trail]) if trail else np.zeros((0, 2))
        out[rid] = float(np.sqrt((np.diff(pts, axis=0) ** 2).sum(axis=1)).sum()) if len(pts) > 1 else 0.0
    return out
