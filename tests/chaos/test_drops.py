"""Chaos: every agent drops 20 % of what it sends; every task is still awarded exactly once."""

from __future__ import annotations

import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.runtime.negotiate import negotiate
from tendernet.protocol.instance import check_plan

pytestmark = pytest.mark.slow


@pytest.mark.parametrize("seed", range(10))
def test_drop_20_percent_every_task_awarded_once(seed, tmp_path):
    inst = load_instance("paper-fig10")
    plan = negotiate(inst, drop=0.2, seed=seed, timeout_s=90.0, workdir=tmp_path)
    check_plan(plan, inst)
    assert not plan.unassigned
    assert sorted(t for r in plan.routes.values() for t in r) == sorted(t.id for t in inst.tasks)


def test_tenderer_killed_mid_order_under_drops(tmp_path):
    """The tenderer dies while rounds are running and 10 % of messages are lost: the next
    robot takes the order over and every job still ends with exactly one live holder."""
    import time

    from tendernet.agent.roles.election import tenderer_of
    from tendernet.agent.runtime.feeder import FleetClient, holders, jobs_of
    from tendernet.agent.runtime.procs import LOOPBACK_TIMING, Fleet, fleet_for, free_ports

    inst = load_instance("paper-fig11")
    config = fleet_for(inst, f"chaos{tmp_path.name[-6:]}".replace("_", ""), free_ports(len(inst.robots)),
                       LOOPBACK_TIMING)
    fleet = Fleet(config, tmp_path, drop=0.1, seed=3)
    everyone = {r.id for r in inst.robots}
    try:
        fleet.start()
        with FleetClient(config, supervisor=fleet) as client:
            client.wait_ready(timeout_s=30.0)  # every robot sees every token: one tenderer elected
            jobs = jobs_of(inst, 0)
            order = client.order("wave0", jobs)
            client.submit(order)
            victim = tenderer_of("wave0", everyone)
            deadline = time.monotonic() + 30
            out = 0
            while time.monotonic() < deadline and out < 5:  # kill it once a few jobs are out
                out = sum(len(c.contracts) for c in client.contracts().values())
                time.sleep(0.05)
            assert out >= 5, "the order never got going"
            fleet.kill(victim)
            # the feeder repeats the order (it does not know who tenders); the take-over finishes it
            contracts = client.wait_allocated(order, 90.0)
            held = holders(contracts, "wave0")
            assert victim not in contracts
            assert all(len(held[j.job_id]) == 1 and held[j.job_id][0] != victim for j in jobs)
            assert "taking over order wave0" in "".join(fleet.log_path(r).read_text() for r in everyone - {victim})
    finally:
        fleet.stop()
