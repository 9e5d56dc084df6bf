"""The authority table (roles/authority.py): a rule for every wire type, default deny, robots only
where robots speak."""

from __future__ import annotations

import typing

import pytest

from tendernet.agent.roles.authority import FROM_ROBOTS, RULES, Authority
from tendernet.agent.runtime.orderbook import OrderBook
from tendernet.protocol import messages
from tendernet.protocol.messages import (
    Bid,
    Capabilities,
    Clock,
    Contracts,
    DriveCommand,
    JobSpec,
    Msg,
    Order,
)

ROBOTS = frozenset({"r1", "r2", "r3"})


def authority(book: OrderBook | None = None) -> Authority:
    return Authority("r1", book or OrderBook(), set(ROBOTS), lambda: (), 1.0, robots=ROBOTS)


def test_every_wire_type_has_a_rule():
    wire = set(typing.get_args(messages.Wire))
    assert len(wire) >= 19  # (the union as it stands; a scan that found nothing would pass)
    assert wire - set(RULES) == set(), "a wire type with no authority rule is refused by every robot"
    assert set(RULES) - wire == set()


def test_a_type_with_no_rule_is_refused():
    class Novel(Msg, frozen=True, tag="novel"):  # a new wire type somebody forgot to give a rule
        pass

    why = authority().refusal(Novel(sender="r2", msg_id="m"), [])
    assert why is not None and "default deny" in why
    # and the coverage test above would catch it once it joins the union
    assert Novel not in RULES


def test_only_robots_of_the_fleet_file_speak_where_robots_speak():
    a = authority()
    bid = Bid(sender="ops", msg_id="m", order_id="o", round=1, robot="ops", job_id="j", bid=1.0, new_cost=1.0,
              completion_s=1.0, current_s=0.0)
    assert a.refusal(bid, []) == "is no robot of the fleet file"
    caps = Capabilities(sender="ghost", msg_id="m", robot="ghost", capabilities={}, speed=1.0, position=(0.0, 0.0))
    assert a.refusal(caps, []) == "is no robot of the fleet file"
    assert Order not in FROM_ROBOTS  # clients submit orders
    order = Order(sender="mes", msg_id="m", order_id="o", jobs=[JobSpec(job_id="j", at=(0.0, 0.0))])
    assert a.refusal(order, []) is None


@pytest.mark.parametrize("msg", [
    Contracts(sender="r2", msg_id="m", robot="r2", contracts=[]),
    DriveCommand(sender="r2", msg_id="m", robot="r2", cmd_id="c", action="goto", x=1.0, y=1.0),
    Clock(sender="r2", msg_id="m", t=1.0, speedup=1.0),
], ids=lambda m: type(m).__name__)
def test_answers_and_the_twin_s_messages_are_refused_on_an_agent_s_keys(msg):
    assert authority().refusal(msg, []) is not None
