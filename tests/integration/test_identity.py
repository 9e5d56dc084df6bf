"""One robot id, one agent, with real processes: a second agent claiming a live id exits
with a one-line error naming the other (issue 8: both used to accept and journal the same jobs)."""

from __future__ import annotations

import subprocess
import sys

import msgspec

from tendernet.agent.catalog import load_instance
from tendernet.agent.runtime.feeder import FleetClient
from tendernet.agent.runtime.procs import Fleet, fleet_for, free_ports
from tendernet.protocol.fleet import dump_fleet


def test_a_second_agent_with_a_live_robot_id_exits_with_one_line(tmp_path):
    inst = load_instance("paper-fig10")
    cfg = fleet_for(inst, f"dup{tmp_path.name[-6:]}".replace("_", ""), free_ports(len(inst.robots)))
    fleet = Fleet(cfg, tmp_path)
    fleet.start(["Robot1", "Robot2"])
    try:
        with FleetClient(cfg, supervisor=fleet) as client:  # the two link up: each sees both tokens
            client.wait_ready({"Robot1", "Robot2"}, timeout_s=30.0)
        elsewhere = [msgspec.structs.replace(r, listen=f"tcp/127.0.0.1:{free_ports(1)[0]}") if r.id == "Robot1"
                     else r for r in cfg.robots]  # the same id on another endpoint, as a misconfigured host would
        other = dump_fleet(msgspec.structs.replace(cfg, robots=elsewhere), tmp_path / "elsewhere.json")
        res = subprocess.run([sys.executable, "-m", "tendernet.agent", "agent", "--robot", "Robot1", "--config",
                              str(other), "--journal", str(tmp_path / "second.json"), "--max-s", "30"],
                             capture_output=True, text=True, timeout=90)
        last = res.stderr.strip().splitlines()[-1]
        assert res.returncode == 2, res.stderr[-2000:]
        assert last.startswith("tendernet: error: robot Robot1 is already live") and "Traceback" not in res.stderr
        assert not (tmp_path / "second.json").exists()  # it never accepted anything
        fleet.check()  # the first one goes on
    finally:
        fleet.stop()
