"""Two `tendernet order` processes under one client name at once (authority issue, finding 8).

Found by the fault campaign: feeder B, started 1.5 s after feeder A and also the default
client `feeder`, numbered its messages from its own, later clock, so everything A sent
afterwards was "older than the window" at every robot: A's next wave was never tendered and
A failed.  A principal may run several processes (an operator's two terminals, two order
connectors with one certificate); the replay windows are per process now
(protocol/replay.py), so both feeders' every wave is allocated."""

from __future__ import annotations

import os

import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.runtime.feeder import FleetClient, jobs_of
from tendernet.agent.runtime.procs import fleet_for, free_ports
from tendernet.protocol.fleet import dump_fleet
from tests.integration.conftest import FAST
from tests.integration.test_fleet_cli import start_up, stop_up

pytestmark = pytest.mark.slow


def test_two_clients_under_one_name_each_have_every_order_allocated(tmp_path):
    inst = load_instance("paper-fig10")
    name = f"two{os.getpid()}"
    config = fleet_for(inst, name, free_ports(len(inst.robots)), FAST)
    fleet_file = dump_fleet(config, tmp_path / "fleet.json")
    up, reader = start_up(str(fleet_file), cwd=tmp_path)
    jobs = jobs_of(inst, 0)
    try:
        reader.until(lambda ln: "robots live" in ln, timeout_s=60)
        with FleetClient(config) as first:  # the default client name, feeder
            first.wait_ready({r.id for r in config.robots})
            first.wait_allocated(first.order("a", jobs[:12]), timeout_s=30)
            # a second process of the same principal starts later: its numbers start at its later clock
            with FleetClient(config) as second:
                assert second.sender == first.sender
                second.wait_allocated(second.order("b", jobs[12:18]), timeout_s=30)
                # the first one's next order comes after the second's numbers: it is not "old"
                first.wait_allocated(first.order("a2", jobs[18:]), timeout_s=30)
    finally:
        stop_up(up, reader)
