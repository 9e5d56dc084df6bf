"""Roles bound to principals (authority issue, findings 2 and 4): only the robots of the fleet
file are robots.  A client that declares a robot token is not counted live, and an order its
name would win the election over is tendered by a real robot; announcements from names the
fleet file does not list are not kept (2,000 invented names grew every agent by ~500 MiB)."""

from __future__ import annotations

import pytest

from tendernet.agent.roles.election import tenderer_of
from tendernet.protocol import keys
from tendernet.protocol.messages import Capabilities, encode
from tests.unit.runtime.test_agent_loop import FLEET, Rig, six_jobs


def test_a_client_declaring_a_robot_token_is_no_robot_and_an_order_it_would_win_is_tendered():
    rig = Rig()
    rig.feeder.declare_token(keys.alive(FLEET, "ops"))  # a client (the feeder's bus) posing as robot "ops"
    for _ in range(5):
        rig.sweep()
    assert all("ops" not in a.members.live for a in rig.agents.values())
    robots = set(rig.agents)
    order_id = next(o for o in (f"o{k}" for k in range(200)) if tenderer_of(o, robots | {"ops"}) == "ops")
    order = six_jobs(order_id)
    rig.submit(order)
    rig.run_until(lambda: rig.allocated_once(order_id), max_s=60)


def test_announcements_from_names_the_fleet_file_does_not_list_are_not_kept():
    rig = Rig()
    for _ in range(5):
        rig.sweep()
    for k in range(300):
        name = f"ghost{k}"
        caps = Capabilities(sender=name, msg_id=f"{name}.1.0", robot=name, capabilities={"move": 1.0}, speed=1.0,
                            position=(0.0, 0.0))
        rig.feeder.put(keys.caps(FLEET, name), encode(caps))
    rig.sweep()
    assert all(set(a.members.caps) <= set(rig.agents) for a in rig.agents.values())


def test_a_flood_of_large_orders_is_bounded_by_its_work_and_another_client_s_order_allocates():
    """Finding 3: 300 orders of 5000 jobs from one client within its rate took every agent to
    1.3 GiB and starved an honest order.  The work a submitter may have in flight is bounded."""
    from tendernet.agent.runtime.orderbook import MAX_JOBS_PER_SUBMITTER
    from tendernet.protocol.messages import MAX_JOBS, JobSpec, Order

    rig = Rig()
    for _ in range(5):
        rig.sweep()
    flood = rig.net.bus("mes")
    n = MAX_JOBS_PER_SUBMITTER // MAX_JOBS + 2
    for k in range(n):  # jobs nobody can do: tendered at once as unassignable, never executed
        jobs = [JobSpec(job_id=f"j{i}", at=(1.0, 1.0), requires={"fly": 1.0}) for i in range(MAX_JOBS)]
        flood.put(keys.order(FLEET, "mes", f"big{k}"), encode(Order(sender="mes", msg_id=f"m{k}",
                                                                    order_id=f"big{k}", jobs=jobs)))
    for _ in range(3):
        rig.sweep(0.001)
    for agent in rig.agents.values():
        assert agent.book.jobs_by_submitter["mes"] <= MAX_JOBS_PER_SUBMITTER
        assert sum(1 for o in agent.book.orders if o.startswith("big")) == MAX_JOBS_PER_SUBMITTER // MAX_JOBS
    rig.submit(six_jobs("honest"))  # another client
    rig.run_until(lambda: rig.allocated_once("honest"), max_s=60)


def _claim(rig: Rig, claimant: str, bus) -> tuple[str, dict]:
    """A take-over of the settled order o1 claimed by ``claimant`` (one state above the known epoch)."""
    from tendernet.protocol.messages import OrderState

    tender = rig.tender("o1")
    tenderer = tender.me
    state = OrderState(sender=claimant, msg_id=f"{claimant}.1.1", order_id="o1", tenderer=claimant, assigned={},
                       pool=[], epoch=tender.epoch + 1)
    before = {j: list(h) for j, h in rig.holders("o1").items()}
    bus.put(keys.news(FLEET, claimant, "o1"), encode(state))
    for _ in range(40):
        rig.sweep()
    return tenderer, before


@pytest.mark.parametrize("claimant", ["ops", "twin", "ghost"])
def test_a_take_over_claimed_by_no_robot_of_the_fleet_changes_nothing(claimant):
    """Finding 1 for principals that are not robots: a client, the twin, an invented name with
    its own token.  The real tenderer keeps the order and every job keeps its holder."""
    rig = Rig()
    rig.allocate_six()
    bus = rig.net.bus(claimant)
    bus.declare_token(keys.alive(FLEET, claimant))  # it even declares a robot token
    tenderer, before = _claim(rig, claimant, bus)
    assert rig.tender("o1") is not None and rig.holders("o1") == before
    assert all(a.book.believed("o1") == tenderer for a in rig.agents.values())


@pytest.mark.xfail(reason="finding 1, open: a live robot of the fleet file can still claim a take-over "
                          "(the earned take-over is the authority issue's next step)", strict=True)
def test_a_take_over_claimed_by_a_live_robot_that_has_no_right_to_it_changes_nothing():
    rig = Rig()
    rig.allocate_six()
    tenderer = tenderer_of("o1", set(rig.agents))
    claimant = next(r for r in sorted(rig.agents) if r != tenderer)
    _, before = _claim(rig, claimant, rig.agents[claimant].bus)
    assert all(a.book.believed("o1") == tenderer for a in rig.agents.values())
    assert rig.holders("o1") == before
