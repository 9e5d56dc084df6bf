"""The documented real-robot driver (docs/twin-and-drivers.md): the conformance kit, a simulated bridge."""

from __future__ import annotations

import json
import math
import socket
import threading
from collections.abc import Callable
from pathlib import Path

import pytest

from tendernet.agent.drivers.base import Driver
from tendernet.agent.drivers.conformance import Harness, run_all
from tendernet.agent.drivers.jsonline import JsonLineDriver, TcpLink

ROOT = Path(__file__).resolve().parents[3]
DRIVERS_DOC = ROOT / "docs" / "twin-and-drivers.md"


class SimulatedBridge:
    """A vendor bridge in one process: an omnidirectional chassis and an arm, on a simulated clock.

    ``advance(dt)`` is the harness's ``wait``: it moves simulated time on, so the kit's
    checks run in milliseconds and deterministically.  It hands the driver its lines as bytes,
    as they would cross the wire.
    """

    SPEED, DWELL_PER_PIECE, STEP = 1.5, 6.0, 0.01

    def __init__(self, start: tuple[float, float]) -> None:
        self.t, self.x, self.y = 100.0, *start
        self.mode, self.load = "idle", 0
        self.cmd: dict | None = None
        self.dwell_until = 0.0
        self.sent_ops: list[dict] = []
        self._callback: Callable[[bytes], None] = lambda line: None

    # the Link protocol, as the driver sees it
    def send(self, line: dict) -> None:
        self.sent_ops.append(json.loads(json.dumps(line)))  # what would cross the wire
        if line["op"] == "stop":
            if self.cmd is not None:
                self._emit({"done": self.cmd["id"], "kind": "cancelled", "t": self.t})
            self.cmd, self.mode = None, "idle"
        elif line["op"] == "goto":
            self.cmd, self.mode = line, "moving"
        else:
            self.cmd, self.mode = line, "dwell"
            self.dwell_until = self.t + self.DWELL_PER_PIECE * line["pieces"]

    def on_line(self, callback: Callable[[bytes], None]) -> None:
        self._callback = callback

    def close(self) -> None:
        pass

    def _emit(self, line: dict) -> None:
        self._callback(json.dumps(line).encode())

    def advance(self, dt: float) -> None:
        for _ in range(max(1, round(dt / self.STEP))):
            self.t += self.STEP
            if self.mode == "moving" and self.cmd is not None:
                gap = math.hypot(self.cmd["x"] - self.x, self.cmd["y"] - self.y)
                step = self.SPEED * self.STEP
                if gap <= step:
                    self.x, self.y, self.mode = self.cmd["x"], self.cmd["y"], "idle"
                    self._emit({"done": self.cmd["id"], "kind": "arrived", "t": self.t})
                    self.cmd = None
                else:
                    self.x += step * (self.cmd["x"] - self.x) / gap
                    self.y += step * (self.cmd["y"] - self.y) / gap
            elif self.mode == "dwell" and self.cmd is not None and self.t >= self.dwell_until:
                self.load += self.cmd["pieces"] if self.cmd["op"] == "pick" else -self.cmd["pieces"]
                self.mode = "idle"
                self._emit({"done": self.cmd["id"], "kind": "done", "t": self.t})
                self.cmd = None
        self._emit({"state": {"x": self.x, "y": self.y, "mode": self.mode, "t": self.t, "load": self.load}})


def test_the_driver_implements_the_protocol():
    assert isinstance(JsonLineDriver(link=SimulatedBridge((0.0, 0.0))), Driver)


def test_it_passes_the_conformance_kit():
    bridge = SimulatedBridge((2.0, 2.0))
    driver = JsonLineDriver(robot="R1", link=bridge)
    run_all(Harness(driver=driver, wait=bridge.advance, start=(2.0, 2.0), reachable=(6.0, 5.0)))
    gotos = [op for op in bridge.sent_ops if op["op"] == "goto" and op["id"] == "conf-goto-1"]
    assert len(gotos) == 1  # the repeated command was not sent twice


def test_the_kit_fails_a_driver_whose_robot_never_arrives():
    """The kit is only worth something if it fails a bad driver: here, a bridge that never moves."""

    class StuckBridge(SimulatedBridge):
        SPEED = 0.0

    bridge = StuckBridge((2.0, 2.0))
    h = Harness(driver=JsonLineDriver(link=bridge), wait=bridge.advance, start=(2.0, 2.0), reachable=(6.0, 5.0),
                timeout_s=3.0)
    with pytest.raises(AssertionError, match="no completion for 'conf-goto-1'"):
        run_all(h)


def test_it_talks_json_lines_over_tcp():
    """The real link: a bridge on a loopback socket answers a goto with its completion."""
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen(1)
        port = server.getsockname()[1]
        got: list[str] = []

        def bridge() -> None:
            conn, _ = server.accept()
            with conn, conn.makefile("rwb") as f:
                line = json.loads(f.readline())
                got.append(line["op"])
                f.write(json.dumps({"done": line["id"], "kind": "arrived", "t": 1.0}).encode() + b"\n")
                f.flush()
                f.readline()  # until the driver hangs up

        thread = threading.Thread(target=bridge, daemon=True)
        thread.start()
        done = threading.Event()
        driver = JsonLineDriver(robot="R1", host="127.0.0.1", port=port)
        driver.on_complete(lambda c: done.set() if c.kind == "arrived" else None)
        driver.goto(1.0, 2.0, "c1", job_id="j1")
        assert done.wait(5.0)
        driver.close()
        thread.join(5.0)
    assert got == ["goto"] and isinstance(driver.link, TcpLink)


def test_the_docs_show_this_driver_verbatim():
    """The example in docs/twin-and-drivers.md is this module's code, so it cannot drift from what the tests run."""
    doc = DRIVERS_DOC.read_text()
    start = doc.index("<!-- driver-example:start -->")
    end = doc.index("<!-- driver-example:end -->")
    block = doc[start:end].split("```python\n", 1)[1].rsplit("```", 1)[0]
    code = (ROOT / "agent" / "drivers" / "jsonline.py").read_text()
    assert block.strip() and block in code
