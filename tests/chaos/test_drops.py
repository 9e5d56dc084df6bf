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
    from tendernet.agent.runtime.negotiate import (
        Fleet,
        Observer,
        allocate_wave,
        fleet_for,
        free_ports,
        holders,
        jobs_of,
    )
    from tendernet.protocol.fleet import TimingSettings
    from tendernet.protocol.messages import Order

    inst = load_instance("paper-fig11")
    config = fleet_for(inst, f"chaos{tmp_path.name[-6:]}".replace("_", ""), free_ports(len(inst.robots)),
                       TimingSettings(bid_deadline_s=0.5, confirm_deadline_s=0.3, award_retries=4))
    fleet = Fleet(config, tmp_path, drop=0.1, seed=3)
    everyone = {r.id for r in inst.robots}
    try:
        fleet.start()
        with Observer(config) as obs:
            obs.wait_for(everyone, timeout_s=30.0, fleet=fleet)
            time.sleep(1.0)
            jobs = jobs_of(inst, 0)
            order = Order(sender="feeder", msg_id=obs.next_id(), order_id="wave0", jobs=jobs)
            obs.submit(order)
            victim = tenderer_of("wave0", everyone)
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:  # kill it once a few jobs are out
                if sum(len(c.contracts) for c in obs.contracts().values()) >= 5:
                    break
                time.sleep(0.05)
            fleet.kill(victim)
            # the feeder repeats the order (it does not know who tenders); the take-over finishes it
            contracts = allocate_wave(obs, order, {j.job_id for j in jobs}, 90.0)
            held = holders(contracts, "wave0")
            assert victim not in contracts
            assert all(len(held[j.job_id]) == 1 and held[j.job_id][0] != victim for j in jobs)
    finally:
        fleet.stop()
