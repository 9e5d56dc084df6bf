"""Roles bound to principals (authority issue, findings 2 and 4): only the robots of the fleet
file are robots.  A client that declares a robot token is not counted live, and an order its
name would win the election over is tendered by a real robot; announcements from names the
fleet file does not list are not kept (2,000 invented names grew every agent by ~500 MiB)."""

from __future__ import annotations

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
