"""Real agent processes over Zenoh on 127.0.0.1 (multicast off), cleaned up by PID."""

from __future__ import annotations

import pytest
from tendernet.agent.runtime.negotiate import Fleet, Observer, fleet_for, free_ports
from tendernet.protocol.fleet import TimingSettings

FAST = TimingSettings(bid_deadline_s=0.5, confirm_deadline_s=0.3, award_retries=4)


@pytest.fixture
def running_fleet(tmp_path):
    """Start the agents of an instance; yields (fleet, observer); always stops them."""
    started: list[Fleet] = []
    observers: list[Observer] = []

    def start(inst, drop: float = 0.0, seed: int = 0):
        config = fleet_for(inst, f"t{len(started)}x{tmp_path.name[-6:]}".replace("_", ""),
                           free_ports(len(inst.robots)), FAST)
        fleet = Fleet(config, tmp_path, drop=drop, seed=seed)
        started.append(fleet)
        fleet.start()
        obs = Observer(config).__enter__()
        observers.append(obs)
        obs.wait_for({r.id for r in inst.robots}, timeout_s=30.0, fleet=fleet)
        return fleet, obs

    yield start
    for obs in observers:
        obs.__exit__(None, None, None)
    for fleet in started:
        fleet.stop()
