"""A secured fleet over real TLS on distinct loopback addresses, set up only with `tendernet certs`.

Every robot listens on its own address (127.0.0.11, .12, .13: all of 127/8 is loopback on
Linux), so ``verify_name_on_connect`` checks a real, distinct subjectAltName per peer.
The certificates are made by the CLI (``certs init``, ``certs issue``), checked by it
(``certs check``), and every process builds its Zenoh config from the fleet file's
``[tls]`` section (protocol/security.py), as deployed.

What is shown, with one process per peer (tests/integration/tlspeer.py opens exactly the
config an agent opens):

* a certificate can speak only under its own ``tn/<fleet>/from/<name>/`` keys: a robot's
  puts and token under another robot's keys, under a wildcard, or outside the key
  scheme, and a client's forged reply, never reach a receiver, while its own do;
* a peer with a certificate of another CA, or with none, gets no link at all; one with a
  certificate of the fleet CA whose name is not a principal links, but receives nothing
  and nothing it sends arrives.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tendernet.agent.runtime.procs import LOOPBACK_LEASE_MS, LOOPBACK_TIMING, free_ports
from tendernet.protocol import keys, security
from tests.cli import run_cli
from tests.integration.conftest import LineReader

pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parents[2]
HOSTS = {"Robot1": "127.0.0.11", "Robot2": "127.0.0.12", "Robot3": "127.0.0.13"}


def cli(*args: str, cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    return run_cli(*args, cwd=cwd, timeout=timeout, wide=True)


def ok(res: subprocess.CompletedProcess) -> str:
    assert res.returncode == 0, res.stderr
    return res.stdout


def secured_fleet(tmp_path: Path, name: str, starts: dict[str, tuple[float, float]] | None = None) -> Path:
    """The documented steps: a fleet CA, one certificate per robot with its host, one for ops, the fleet file."""
    ok(cli("certs", "init", "--fleet", name, cwd=tmp_path))
    for robot, host in HOSTS.items():
        ok(cli("certs", "issue", robot, "--host", host, cwd=tmp_path))
    ok(cli("certs", "issue", "ops", "--client", cwd=tmp_path))
    starts = starts or {r: (float(k), 0.0) for k, r in enumerate(HOSTS)}
    t = LOOPBACK_TIMING
    lines = [f'name = "{name}"', "[zenoh]", f"lease_ms = {LOOPBACK_LEASE_MS}", "[timing]",
             f"bid_deadline_s = {t.bid_deadline_s}", f"confirm_deadline_s = {t.confirm_deadline_s}",
             f"award_retries = {t.award_retries}", "[tls]", 'dir = "certs"', 'clients = ["ops"]']
    for robot, host in HOSTS.items():
        port = free_ports(1, host)[0]
        x, y = starts[robot]
        lines += ["[[robots]]", f'id = "{robot}"', f"start = [{x}, {y}]", "capabilities = { move = 1 }",
                  f'listen = "tls/{host}:{port}"']
    fleet_file = tmp_path / "fleet.toml"
    fleet_file.write_text("\n".join(lines) + "\n")
    assert "4 certificates of fleet" in ok(cli("certs", "check", "--config", str(fleet_file), cwd=tmp_path))
    return fleet_file


class Peer:
    """One tlspeer process."""

    def __init__(self, spec: dict) -> None:
        self.proc = subprocess.Popen([sys.executable, "-m", "tests.integration.tlspeer", json.dumps(spec)], cwd=ROOT,
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                     text=True)
        self.out = LineReader(self.proc)

    def ready(self) -> int:
        return json.loads(self.out.until(lambda ln: '"ready"' in ln, timeout_s=30))["ready"]

    def go(self) -> None:
        assert self.proc.stdin is not None
        self.proc.stdin.write("go\n")
        self.proc.stdin.flush()

    def result(self) -> dict:
        return json.loads(self.out.until(lambda ln: '"got"' in ln, timeout_s=30))

    def stop(self) -> None:
        if self.proc.poll() is None:
            self.proc.kill()
        self.proc.wait(timeout=10)
        if self.proc.stdin is not None:
            self.proc.stdin.close()


def run_peers(specs: dict[str, dict]) -> tuple[dict[str, int], dict[str, dict]]:
    peers = {name: Peer(spec) for name, spec in specs.items()}
    try:
        ready = {name: p.ready() for name, p in peers.items()}
        for p in peers.values():
            p.go()
        return ready, {name: p.result() for name, p in peers.items()}
    finally:
        for p in peers.values():
            p.stop()


def test_a_certificate_speaks_only_as_itself_and_outsiders_get_nothing(tmp_path):
    name = f"sec{os.getpid()}"
    fleet = str(secured_fleet(tmp_path, name))
    ok(cli("certs", "issue", "rogue", "--host", "127.0.0.14", cwd=tmp_path))  # the fleet CA's, but not listed
    ok(cli("certs", "init", "--fleet", name, "--dir", "other", cwd=tmp_path))  # another CA ...
    ok(cli("certs", "issue", "Robot2", "--host", "127.0.0.12", "--dir", "other", cwd=tmp_path))  # ... same name
    root = f"tn/{name}"

    def say(p: str) -> str:
        return security.speaker_root(name, p)

    everything = {"subscribe": [f"{root}/**"], "liveliness": [f"{root}/**"]}
    intruder_puts = lambda who: [[f"{say('Robot2')}/to/Robot1", f"{who} forged inbox"],  # noqa: E731
                                 [f"{say('Robot1')}/news/o1", f"{who} forged news"],
                                 [f"{say('ops')}/order/o9", f"{who} forged order"],
                                 [f"{say(who)}/order/o9", f"{who} own order"]]
    certs = tmp_path / "certs"
    specs = {
        "Robot1": {"fleet": fleet, "as": "Robot1", **everything, "wait_peers": 4},
        "Robot3": {"fleet": fleet, "as": "Robot3", **everything, "wait_peers": 4},
        "Robot2": {"fleet": fleet, "as": "Robot2", "wait_peers": 4,
                   "tokens": [f"{say('Robot2')}/alive", f"{say('Robot3')}/alive"],
                   "put": [[f"{say('Robot2')}/caps", "Robot2 own caps"],
                           [f"{say('Robot1')}/news/o1", "Robot2 forged news"],
                           [f"{say('Robot3')}/to/Robot1", "Robot2 forged inbox"],
                           [f"{say('Robot1')}/reply/o1", "Robot2 forged reply"],
                           [f"{root}/from/**", "Robot2 wildcard"],
                           [f"{root}/robot/Robot1/inbox", "Robot2 outside the scheme"]]},
        "ops": {"fleet": fleet, "as": "ops", "wait_peers": 3,
                "put": [[f"{say('ops')}/order/o1", "ops own order"],
                        [f"{say('Robot2')}/reply/o1", "ops forged reply"]]},
        "rogue": {"fleet": fleet, "as": "ops", "cert": str(certs / "rogue.pem"), "key": str(certs / "rogue.key"),
                  "no_acl": True, **everything, "wait_peers": 3, "tokens": [f"{say('rogue')}/alive"],
                  "put": intruder_puts("rogue")},
        "otherca": {"fleet": fleet, "as": "ops", "cert": str(tmp_path / "other/Robot2.pem"),
                    "key": str(tmp_path / "other/Robot2.key"), "ca": str(tmp_path / "other/ca.pem"), "no_acl": True,
                    **everything, "tokens": [f"{say('Robot2')}/alive"], "put": intruder_puts("otherca")},
        "nocert": {"fleet": fleet, "as": "ops", "no_cert": True, **everything, "put": intruder_puts("nocert")},
    }
    ready, res = run_peers(specs)
    assert ready["Robot1"] == 4 and ready["rogue"] == 3, ready  # the fleet CA's unlisted cert links ...
    assert res["otherca"]["peers"] == 0 and res["nocert"]["peers"] == 0, res  # ... the others never do
    for receiver in ("Robot1", "Robot3"):
        puts = sorted((k, p) for kind, k, p in res[receiver]["got"] if kind == "put")
        assert puts == sorted([(f"{say('ops')}/order/o1", "ops own order"),
                               (f"{say('Robot2')}/caps", "Robot2 own caps")]), res[receiver]
        live = [(kind, k) for kind, k, _ in res[receiver]["got"] if kind.startswith("live")]
        assert live == [("live-SampleKind.PUT", f"{say('Robot2')}/alive")], live
        assert res[receiver]["tokens"] == [f"{say('Robot2')}/alive"]
    for intruder in ("rogue", "otherca", "nocert"):  # nothing but the echo of its own puts
        got = res[intruder]["got"]
        assert {p.split()[0] for kind, _, p in got if kind == "put"} <= {intruder}, got
        assert {k for kind, k, _ in got if kind != "put"} <= set(specs[intruder].get("tokens", [])), got
        assert set(res[intruder]["tokens"]) <= set(specs[intruder].get("tokens", [])), res[intruder]


# --- the whole fleet -----------------------------------------------------------------------------


def test_a_secured_fleet_set_up_with_the_certs_cli_allocates_and_forgers_change_nothing(tmp_path):
    """Three agents, ``up`` / ``order`` / ``status`` as ``ops``; then an unlisted certificate and
    Robot2's own one forge the order's tenderer (a Cancel to a job's holder) and ops (an order):
    the ACL drops both at the receivers, so every job is still held once by the same robot."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime.fleetctl import fleet_status
    from tendernet.protocol.fleet import load_fleet
    from tendernet.protocol.messages import Cancel, JobSpec, Order, encode
    from tests.integration.test_fleet_cli import start_up, stop_up

    inst = load_instance("paper-fig10")
    name = f"secf{os.getpid()}"
    fleet = secured_fleet(tmp_path, name, {r.id: tuple(r.start) for r in inst.robots})
    cfg = load_fleet(fleet)
    ok(cli("certs", "issue", "rogue", "--host", "127.0.0.14", cwd=tmp_path))
    up, reader = start_up(str(fleet), "--fresh", cwd=tmp_path)
    try:
        reader.until(lambda ln: "robots live" in ln, timeout_s=90)
        out = ok(cli("order", "paper-fig10", "--config", str(fleet), "--as", "ops", "--id", "o1", cwd=tmp_path))
        assert "24 jobs allocated" in out
        status = ok(cli("status", "--config", str(fleet), "--as", "ops", cwd=tmp_path))
        assert "3 of 3 robots live" in status and "order o1: tenderer" in status, status
        before, states = fleet_status(cfg, identity="ops")
        tenderer = next(st.tenderer for st in states if st.order_id == "o1")
        victim = next(r for r, c in before.items() if r not in (tenderer, "Robot2") and c.contracts)
        job = next(h.job.job_id for h in before[victim].contracts if h.order_id == "o1")
        cancel = encode(Cancel(sender=tenderer, msg_id="forged.1", order_id="o1", job_id=job, robot=victim)).hex()
        order = encode(Order(sender="ops", msg_id="forged.2", order_id="o9",
                             jobs=[JobSpec(job_id="j1", at=(1.0, 1.0))])).hex()
        forgeries = [[keys.inbox(name, tenderer, victim), cancel, "hex"], [keys.order(name, "ops", "o9"), order, "hex"]]
        certs = tmp_path / "certs"
        run_peers({
            "rogue": {"fleet": str(fleet), "as": "ops", "cert": str(certs / "rogue.pem"),
                      "key": str(certs / "rogue.key"), "no_acl": True, "wait_peers": 3, "put": forgeries},
            "Robot2": {"fleet": str(fleet), "as": "Robot2", "dial_only": True, "no_acl": True, "wait_peers": 3,
                       "put": forgeries},
        })
        after, states = fleet_status(cfg, identity="ops")
        held = {r: sorted(h.job.job_id for h in c.contracts if h.order_id == "o1") for r, c in after.items()}
        assert held == {r: sorted(h.job.job_id for h in c.contracts if h.order_id == "o1")
                        for r, c in before.items()}, f"{victim} lost {job}? {held}"
        assert "o9" not in {st.order_id for st in states}
        assert not any(h.order_id == "o9" for c in after.values() for h in c.contracts)
    finally:
        stop_up(up, reader)


def test_the_twin_joins_a_secured_fleet_with_its_own_certificate_and_the_robots_execute_through_it(tmp_path):
    """The twin (``tendernet world``) is a principal of its own (``twin``): it takes each
    robot's drive commands from that robot's keys and answers under its own; the agents
    execute an order through it over mTLS, and its ground-truth log shows every job done."""
    from tendernet.agent.catalog import load_instance
    from tendernet.protocol.twinlog import read_events
    from tests.integration.test_fleet_cli import start_up, stop_up

    inst = load_instance("paper-fig10")
    name = f"sect{os.getpid()}"
    fleet = secured_fleet(tmp_path, name, {r.id: tuple(r.start) for r in inst.robots})
    twin_host = "127.0.0.15"
    ok(cli("certs", "issue", "twin", "--host", twin_host, cwd=tmp_path))
    port = free_ports(1, twin_host)[0]
    fleet.write_text(fleet.read_text() + f'[twin]\nlisten = "tls/{twin_host}:{port}"\nspeedup = 50.0\n')
    assert "5 certificates of fleet" in ok(cli("certs", "check", "--config", str(fleet), cwd=tmp_path))
    events = tmp_path / "events.jsonl"
    with (tmp_path / "twin.log").open("w") as twin_log:
        world = subprocess.Popen([sys.executable, "-m", "tendernet.agent", "world", "--config", str(fleet),
                                  "--events", str(events)], cwd=tmp_path, stdout=subprocess.DEVNULL, stderr=twin_log)
    up, reader = start_up(str(fleet), "--fresh", cwd=tmp_path)
    try:
        reader.until(lambda ln: "robots live" in ln, timeout_s=90)
        out = ok(cli("order", "paper-fig10", "--config", str(fleet), "--as", "ops", "--id", "o1", cwd=tmp_path))
        assert "24 jobs allocated" in out
        expected = {t.id for t in inst.tasks if t.wave == 0}
        deadline = time.monotonic() + 120
        done: set[str] = set()
        while time.monotonic() < deadline and done != expected:  # bounded: the twin runs 50x real time
            time.sleep(1.0)
            if events.exists():
                done = {e.job_id for e in read_events(events) if e.kind == "arrived" and e.job_id}  # move jobs
        assert world.poll() is None, (tmp_path / "twin.log").read_text()[-2000:]
        assert done == expected, f"not executed: {sorted(expected - done)}"
        # every command came from its robot's own keys: each job was driven by the robot holding it
        drivers = {e.job_id: e.robot for e in read_events(events) if e.kind == "arrived" and e.job_id}
        from tendernet.agent.runtime.fleetctl import fleet_status
        from tendernet.protocol.fleet import load_fleet

        contracts, _ = fleet_status(load_fleet(fleet), identity="ops")
        held = {h.job.job_id: r for r, c in contracts.items() for h in (*c.contracts,) if h.order_id == "o1"}
        assert all(drivers[j] == held[j] for j in held), (drivers, held)
    finally:
        stop_up(up, reader)
        world.terminate()
        world.wait(timeout=30)
