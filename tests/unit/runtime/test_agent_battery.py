"""The agent with a [battery]: its Capabilities carry the driver's state of charge; the roles are wired."""

from __future__ import annotations

import msgspec

from tendernet.agent.drivers.base import DriverState
from tendernet.agent.runtime.agent import Agent
from tendernet.protocol.energy import BatterySettings
from tests.fakes import FakeClock, FakeDriver, FakeNetwork
from tests.unit.runtime.test_agent_loop import fleet_config


def _agent(battery: BatterySettings | None, soc: float | None) -> Agent:
    cfg = msgspec.structs.replace(fleet_config(), battery=battery)
    agent = Agent(cfg, "r1", clock=FakeClock(100.0))
    agent.open(bus=FakeNetwork().bus("r1"), driver=FakeDriver(DriverState(0.0, 0.0, "idle", 0.0, soc=soc)))
    return agent


def test_the_announcement_carries_the_state_of_charge_and_the_bidder_its_reserve_rule():
    agent = _agent(BatterySettings(), 0.42)
    assert agent._my_caps().soc == 0.42
    assert agent.bidder.battery is not None and agent.bidder.battery.soc() == 0.42
    # the open layout has no charging zone: no trips to a charger, and a FakeDriver cannot charge anyway
    assert agent.executor is not None and agent.executor.recharger is None


def test_without_a_battery_nothing_changes():
    agent = _agent(None, 0.42)
    assert agent.bidder.battery is None and agent.executor.recharger is None
    assert _agent(BatterySettings(), None)._my_caps().soc is None
