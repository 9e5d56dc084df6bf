"""``tendernet negotiate``: one agent process per robot on loopback, orders in, a plan out.

The negotiating process itself is only an order source and an observer: it starts the
agents through the supervisor (:mod:`.procs`), waits until every robot sees every
other, submits each wave of the instance through the feeder (:mod:`.feeder`: repeated
until taken, jobs nobody can do not waited for), and reads the plan from the robots'
own contract lists.

The names below other than :func:`negotiate` are re-exported for older callers; new
code imports them from :mod:`.procs` and :mod:`.feeder`.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
import time
from pathlib import Path

from tendernet.agent.runtime.feeder import FleetClient, Wave, holders, jobs_of, plan_from_contracts
from tendernet.agent.runtime.procs import LOOPBACK_TIMING, Fleet, NegotiationError, fleet_for, free_ports
from tendernet.protocol.fleet import TimingSettings
from tendernet.protocol.instance import Instance, Plan


def with_objective(plan: Plan, objective: str) -> Plan:
    """The plan's objective and the variance of its per-robot distance, filled in."""
    lengths = list(plan.per_robot_distance.values())
    mean = sum(lengths) / len(lengths) if lengths else 0.0
    plan.objective = objective
    plan.distance_variance = round(sum((v - mean) ** 2 for v in lengths) / max(len(lengths), 1), 6)
    return plan

__all__ = ["Fleet", "FleetClient", "NegotiationError", "fleet_for", "free_ports", "holders", "jobs_of",
           "negotiate", "plan_from_contracts"]


def negotiate(inst: Instance, drop: float = 0.0, seed: int = 0, timeout_s: float = 120.0,
              workdir: Path | None = None, timing: TimingSettings | None = None,
              progress=lambda wave, n: None, on_wave=lambda wave: None, objective: str | None = None) -> Plan:
    """Allocate ``inst`` with one agent process per robot over Zenoh on loopback.

    ``objective``: what the fleet minimises (its fleet file's ``objective``); None = the instance's.

    ``progress(wave, n_jobs)`` after each wave; ``on_wave`` gets the feeder's :class:`Wave`
    record (its unassignable jobs included).
    """
    t0 = time.monotonic()
    with contextlib.ExitStack() as stack:
        if workdir is None:
            workdir = Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="tendernet-")))
        config = fleet_for(inst, f"neg{os.getpid()}", free_ports(len(inst.robots)), timing or LOOPBACK_TIMING,
                           objective=objective)
        fleet = Fleet(config, workdir, drop=drop, seed=seed)
        stack.callback(fleet.stop)
        fleet.start()
        client = stack.enter_context(FleetClient(config, supervisor=fleet))
        client.wait_ready()

        def done(wave: Wave) -> None:
            progress(wave.wave, len(wave.order.jobs))
            on_wave(wave)

        waves = client.submit_waves(inst, timeout_s=timeout_s, on_wave=done)
        contracts = waves[-1].contracts if waves else {}
        plan = plan_from_contracts(inst, contracts, "runtime-aga-cnp", seed, time.monotonic() - t0,
                                   order_ids={w.order.order_id for w in waves})
        return with_objective(plan, config.objective)
