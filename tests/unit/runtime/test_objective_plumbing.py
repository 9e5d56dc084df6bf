"""The fleet file's objective reaches the roles an agent builds: its bidder and its tenders."""

from __future__ import annotations

import msgspec
import pytest

from tendernet.agent.runtime.agent import Agent
from tendernet.protocol.messages import JobSpec, Order
from tests.fakes import FakeClock
from tests.unit.runtime.test_agent_loop import fleet_config


@pytest.mark.parametrize("objective", ["makespan", "distance", None])
def test_the_fleet_objective_reaches_the_bidder_and_the_tenderer(objective):
    cfg = fleet_config() if objective is None else msgspec.structs.replace(fleet_config(), objective=objective)
    want = objective or "makespan"  # a fleet file without the key minimises the makespan
    agent = Agent(cfg, "r1", clock=FakeClock(100.0))
    assert agent.bidder.objective == want
    order = Order(sender="f", msg_id="o", order_id="o1", jobs=[JobSpec(job_id="j", at=(1.0, 1.0))])
    agent.book.add(order, 100.0)
    agent.book.believe("o1", "r1")
    agent.succession.take_over("o1", {}, 100.0)  # how every tender starts (from what the robots hold)
    assert agent.book.tenders["o1"].objective == want
