"""`tendernet up / order / status / logs` as a user runs them, in separate processes."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
import time

import pytest
from tendernet.agent.catalog import load_instance
from tendernet.agent.runtime.negotiate import fleet_for, free_ports
from tendernet.protocol.fleet import dump_fleet

from tests.integration.conftest import FAST

pytestmark = pytest.mark.slow


def cli(*args: str, cwd, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tendernet.agent", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd)


def test_up_order_status_logs_and_a_dying_agent(tmp_path):
    inst = load_instance("paper-fig10")
    name = f"cli{os.getpid()}"
    fleet_file = dump_fleet(fleet_for(inst, name, free_ports(3), FAST), tmp_path / "fleet.json")
    env_cwd = tmp_path
    up = subprocess.Popen([sys.executable, "-m", "tendernet.agent", "up", str(fleet_file)], cwd=env_cwd,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        lines = []
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline and not any("robots live" in ln for ln in lines):
            lines.append(up.stdout.readline())
        assert any("3 robots live" in ln for ln in lines), lines
        pids = {m.group(1): int(m.group(2)) for ln in lines if (m := re.search(r"started (\S+) \(pid (\d+)\)", ln))}
        assert set(pids) == {"Robot1", "Robot2", "Robot3"}

        res = cli("order", "paper-fig10", "--fleet", name, "--id", "o1", cwd=env_cwd)
        assert res.returncode == 0, res.stderr
        assert "24 jobs allocated" in res.stdout
        res = cli("status", "--fleet", name, cwd=env_cwd)
        assert res.returncode == 0, res.stderr
        assert "3 of 3 robots live" in res.stdout and "order o1: tenderer" in res.stdout
        res = cli("logs", "--fleet", name, cwd=env_cwd)
        assert res.returncode == 0 and "Robot1:" in res.stdout

        os.kill(pids["Robot3"], signal.SIGKILL)  # up reports it, restarts nothing
        reported = ""
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and "exited" not in reported:
            reported = up.stdout.readline()
        assert "agent Robot3 exited with status -9" in reported
        res = cli("status", "--fleet", name, cwd=env_cwd)
        assert "2 of 3 robots live" in res.stdout
    finally:
        up.send_signal(signal.SIGINT)  # Ctrl-C: a clean shutdown of every agent
        rest = up.communicate(timeout=30)[0]
    assert "stopping the fleet" in rest
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)  # gone, not orphaned
