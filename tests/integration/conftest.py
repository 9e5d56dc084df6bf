"""Real agent processes over Zenoh on 127.0.0.1 (multicast off), cleaned up by PID."""

from __future__ import annotations

import queue
import subprocess
import threading
import time

import pytest

from tendernet.agent.runtime.feeder import FleetClient
from tendernet.agent.runtime.procs import LOOPBACK_TIMING, Fleet, fleet_for, free_ports

FAST = LOOPBACK_TIMING


@pytest.fixture
def running_fleet(tmp_path):
    """Start the agents of an instance and wait until every one sees every other;
    yields (fleet, client); always stops them."""
    started: list[Fleet] = []
    clients: list[FleetClient] = []

    def start(inst, drop: float = 0.0, seed: int = 0):
        config = fleet_for(inst, f"t{len(started)}x{tmp_path.name[-6:]}".replace("_", ""),
                           free_ports(len(inst.robots)), FAST)
        fleet = Fleet(config, tmp_path, drop=drop, seed=seed)
        started.append(fleet)
        fleet.start()
        client = FleetClient(config, supervisor=fleet).__enter__()
        clients.append(client)
        client.wait_ready(timeout_s=30.0)
        return fleet, client

    yield start
    for client in clients:
        client.__exit__(None, None, None)
    for fleet in started:
        fleet.stop()


def wait_until(condition, timeout_s: float, what: str, poll_s: float = 0.1):
    """Poll ``condition`` (bounded in time); return its first truthy value or fail naming ``what``."""
    deadline = time.monotonic() + timeout_s
    while True:
        value = condition()
        if value:
            return value
        if time.monotonic() >= deadline:
            raise AssertionError(f"{what} (not within {timeout_s:.0f}s)")
        time.sleep(poll_s)


class LineReader:
    """A child's stdout read on a thread, so a silent child fails a deadline instead of hanging."""

    def __init__(self, proc: subprocess.Popen) -> None:
        self.lines: list[str] = []
        self._q: queue.Queue[str | None] = queue.Queue()
        self._t = threading.Thread(target=self._pump, args=(proc,), daemon=True)
        self._t.start()

    def _pump(self, proc: subprocess.Popen) -> None:
        assert proc.stdout is not None
        with proc.stdout:  # closed at EOF (no unclosed-file warning)
            for line in proc.stdout:
                self._q.put(line)
        self._q.put(None)  # end of output

    def until(self, predicate, timeout_s: float) -> str:
        """The first new line for which ``predicate`` holds; AssertionError at the deadline or EOF."""
        deadline = time.monotonic() + timeout_s
        while (left := deadline - time.monotonic()) > 0:
            try:
                line = self._q.get(timeout=left)
            except queue.Empty:
                break
            if line is None:
                raise AssertionError(f"the output ended before the expected line; so far: {self.lines}")
            self.lines.append(line)
            if predicate(line):
                return line
        raise AssertionError(f"no expected line within {timeout_s:.0f}s; so far: {self.lines}")

    def rest(self, timeout_s: float) -> str:
        """Everything else up to EOF (bounded)."""
        self._t.join(timeout_s)
        out = []
        while True:
            try:
                line = self._q.get_nowait()
            except queue.Empty:
                break
            if line is not None:
                out.append(line)
        self.lines += out
        return "".join(out)
