"""`tendernet up / order / status / logs` as a user runs them, in separate processes."""

from __future__ import annotations

import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.runtime.journal import Journal
from tendernet.agent.runtime.procs import fleet_for, free_ports
from tendernet.protocol.fleet import dump_fleet
from tendernet.protocol.messages import HeldContract, JobSpec
from tests.cli import run_cli
from tests.integration.conftest import FAST, LineReader

pytestmark = pytest.mark.slow


def cli(*args: str, cwd, timeout: float = 120) -> subprocess.CompletedProcess:
    return run_cli(*args, cwd=cwd, timeout=timeout)


def start_up(*args: str, cwd) -> tuple[subprocess.Popen, LineReader]:
    up = subprocess.Popen([sys.executable, "-m", "tendernet.agent", "up", *args], cwd=cwd,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
                          env={**os.environ, "COLUMNS": "500"})  # no wrapping of long lines
    return up, LineReader(up)


def stop_up(up: subprocess.Popen, reader: LineReader) -> str:
    """Ctrl-C: a clean shutdown of every agent; everything `up` said after that."""
    if up.poll() is None:
        up.send_signal(signal.SIGINT)
    try:
        up.wait(timeout=30)
    except subprocess.TimeoutExpired:
        up.kill()
        up.wait(timeout=10)
    return reader.rest(timeout_s=10)


def test_up_order_status_logs_and_a_dying_agent(tmp_path):
    inst = load_instance("paper-fig10")
    name = f"cli{os.getpid()}"
    fleet_file = dump_fleet(fleet_for(inst, name, free_ports(3), FAST), tmp_path / "fleet.json")
    env_cwd = tmp_path
    up, reader = start_up(str(fleet_file), cwd=env_cwd)
    pids: dict[str, int] = {}
    try:
        reader.until(lambda ln: "robots live" in ln, timeout_s=60)
        assert any("3 robots live" in ln for ln in reader.lines), reader.lines
        assert not any("resuming" in ln for ln in reader.lines)  # nothing journaled yet
        pids = {m.group(1): int(m.group(2)) for ln in reader.lines
                if (m := re.search(r"started (\S+) \(pid (\d+)\)", ln))}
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
        reported = reader.until(lambda ln: "exited" in ln, timeout_s=20)
        assert "agent Robot3 exited with status -9" in reported
        res = cli("status", "--fleet", name, cwd=env_cwd)
        assert "2 of 3 robots live" in res.stdout
    finally:
        rest = stop_up(up, reader)
    assert "stopping the fleet" in rest
    for pid in pids.values():
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)  # gone, not orphaned


def _journal(path: Path, robot: str, n: int) -> None:
    held = [HeldContract(order_id="old", job=JobSpec(job_id=f"j{k}", at=(1.0, 1.0 + k)), tenderer="Robot1")
            for k in range(n)]
    Journal(path, robot).save(held)


def test_up_says_which_journals_it_resumes_and_fresh_forgets_them(tmp_path):
    inst = load_instance("paper-fig10")
    name = f"jr{os.getpid()}"
    fleet_file = dump_fleet(fleet_for(inst, name, free_ports(3), FAST), tmp_path / "fleet.json")
    logs = tmp_path / "logs"
    logs.mkdir()
    _journal(logs / "Robot1.journal.json", "Robot1", 3)
    _journal(logs / "Robot2.journal.json", "Robot2", 1)
    up, reader = start_up(str(fleet_file), "--logs", str(logs), cwd=tmp_path)
    try:
        reader.until(lambda ln: "robots live" in ln, timeout_s=60)
    finally:
        stop_up(up, reader)
    said = [ln.strip() for ln in reader.lines if "resuming" in ln]
    assert said == [f"resuming 3 contracts from {logs / 'Robot1.journal.json'} (--fresh forgets them)",
                    f"resuming 1 contracts from {logs / 'Robot2.journal.json'} (--fresh forgets them)"], reader.lines
    # and the agents did resume them
    assert "3 contracts from the journal" in (logs / "Robot1.log").read_text()

    up, reader = start_up(str(fleet_file), "--logs", str(logs), "--fresh", cwd=tmp_path)
    try:
        reader.until(lambda ln: "robots live" in ln, timeout_s=60)
    finally:
        stop_up(up, reader)
    assert not any("resuming" in ln for ln in reader.lines), reader.lines
    assert re.findall(r"(\d+) contracts from the journal", (logs / "Robot1.log").read_text())[-1] == "0"


def test_the_console_script_works_beside_the_users_own_top_level_names(tmp_path):
    """A folder holding protocol.py, agent/ and sim2d.py (a user's own modules of those names)
    does not shadow tendernet's: `tendernet negotiate` and `tendernet run` still work there."""
    (tmp_path / "protocol.py").write_text("raise ImportError('the user protocol.py was imported')\n")
    (tmp_path / "sim2d.py").write_text("raise ImportError('the user sim2d.py was imported')\n")
    (tmp_path / "agent").mkdir()
    (tmp_path / "agent" / "__init__.py").write_text("raise ImportError('the user agent/ was imported')\n")
    script = Path(sys.executable).parent / "tendernet"
    assert script.exists(), script
    for command in ("negotiate", "run"):
        res = subprocess.run([str(script), command, "paper-fig10", "--json"], cwd=tmp_path, capture_output=True,
                             text=True, timeout=240)
        assert res.returncode == 0, (command, res.stderr[-2000:])
        assert '"routes"' in res.stdout, command


def test_up_with_the_twin_executes_what_the_fleet_is_ordered(tmp_path):
    """Issue 11, part 5: `up --twin` starts the twin as well; an order is then driven, not only held."""
    from tendernet.agent.runtime.feeder import FleetClient, jobs_of
    from tendernet.protocol.fleet import load_fleet
    from tendernet.protocol.twinlog import read_events

    inst = load_instance("paper-fig10")
    name = f"tw{os.getpid()}"
    fleet_file = dump_fleet(fleet_for(inst, name, free_ports(3), FAST), tmp_path / "fleet.json")
    logs = tmp_path / "logs"
    up, reader = start_up(str(fleet_file), "--twin", "--speedup", "60", "--logs", str(logs), cwd=tmp_path)
    try:
        reader.until(lambda ln: "robots live" in ln, timeout_s=60)
        assert any("the twin live" in ln for ln in reader.lines), reader.lines
        cfg = load_fleet(logs / "fleet.json")  # what the agents read: the twin's endpoint added
        assert cfg.twin.listen is not None
        with FleetClient(cfg) as client:
            order = client.order("o1", jobs_of(inst, 0))
            client.submit(order)
            contracts = client.wait_done({"o1": [j.job_id for j in order.jobs]}, 120.0)
        assert sum(h.done for c in contracts.values() for h in c.contracts) == len(order.jobs)
        res = cli("top", "--fleet", name, "--once", cwd=tmp_path)  # the live view, one frame of it
        assert res.returncode == 0, res.stderr
        assert "3 of 3 robots live" in res.stdout and "sim s" in res.stdout, res.stdout
        assert "1 delivered" in res.stdout, res.stdout
    finally:
        rest = stop_up(up, reader)
    assert "the twin's record" in rest
    arrived = {e.job_id for e in read_events(logs / "twin-events.jsonl") if e.kind == "arrived"}
    assert arrived == {j.job_id for j in order.jobs}  # every job driven to, in the twin


def test_up_refuses_twin_options_without_the_twin(tmp_path):
    inst = load_instance("paper-fig10")
    fleet_file = dump_fleet(fleet_for(inst, "x", free_ports(3), FAST), tmp_path / "fleet.json")
    res = cli("up", str(fleet_file), "--layout", "paper-warehouse", cwd=tmp_path)
    assert res.returncode == 2 and "add --twin" in res.stderr and "Traceback" not in res.stderr


def test_up_twin_then_order_feeds_customer_orders_that_get_delivered(tmp_path):
    """`up --twin` on the warehouse fleet, `order ORDERS.jsonl` feeds it, `top` shows them delivered."""
    import time

    from tendernet.agent.runtime.feeder import FleetClient
    from tendernet.agent.warehouse.shiftrun import shift_fleet
    from tendernet.protocol.fleet import load_fleet

    root = Path(__file__).resolve().parents[2]
    base = load_fleet(root / "deploy" / "fleets" / "paper-warehouse.toml")
    cfg = shift_fleet(base, "paper-warehouse", 60.0)  # free loopback ports, its own name
    fleet_file = dump_fleet(cfg, tmp_path / "fleet.json")
    assert cli("orders", "generate", "--count", "4", "--seed", "3", "--out", "o.jsonl", cwd=tmp_path).returncode == 0
    logs = tmp_path / "logs"
    up, reader = start_up(str(fleet_file), "--twin", "--speedup", "60", "--logs", str(logs), cwd=tmp_path)
    try:
        reader.until(lambda ln: "robots live" in ln, timeout_s=60)
        res = cli("order", "o.jsonl", "--fleet", cfg.name, cwd=tmp_path)
        assert res.returncode == 0, res.stderr
        assert "4 orders fed" in res.stdout and "twin clock" in res.stdout, res.stdout
        done: set[str] = set()
        with FleetClient(load_fleet(logs / "fleet.json")) as client:
            deadline = time.monotonic() + 120
            while len(done) < 4 and time.monotonic() < deadline:  # bounded
                for c in client.contracts().values():
                    done |= {h.job.job_id for h in c.contracts if h.done}
                time.sleep(0.5)
        assert len(done) >= 4, done
        res = cli("top", "--fleet", cfg.name, "--once", cwd=tmp_path)
        assert res.returncode == 0 and "delivered" in res.stdout, res.stdout
    finally:
        stop_up(up, reader)
