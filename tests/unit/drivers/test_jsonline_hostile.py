"""A hostile or broken JSON-lines bridge cannot stop the driver (authority issue, finding 7).

The simulated bridge of ``test_jsonline_driver.py`` runs behind a real loopback socket
(:class:`SocketBridge`), so what the driver reads is bytes off TCP: hostile lines are
written between the bridge's own, and afterwards the robot must still complete its
commands.  Before the fix 7 of these lines killed the reader thread for good.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import socket
import threading
import time
import tracemalloc
from collections.abc import Callable, Iterator

import pytest
from test_jsonline_driver import SimulatedBridge

from tendernet.agent.drivers.base import Completion
from tendernet.agent.drivers.jsonline import MAX_LINE, JsonLineDriver, LineFramer

TIMEOUT_S = 3.0


class SocketBridge:
    """:class:`SimulatedBridge` behind a listening loopback socket; it accepts again when dropped."""

    def __init__(self, start: tuple[float, float] = (0.0, 0.0)) -> None:
        self.sim = SimulatedBridge(start)
        self.sim.on_line(self._emit)
        self._lock = threading.RLock()  # the sim is driven by the test and by the commands that arrive
        self._conn: socket.socket | None = None
        self.connections = 0
        self._server = socket.socket()
        self._server.bind(("127.0.0.1", 0))
        self._server.listen(4)
        self.port = self._server.getsockname()[1]
        self._thread = threading.Thread(target=self._accept, daemon=True)
        self._thread.start()

    def _accept(self) -> None:
        while True:
            try:
                conn, _ = self._server.accept()
            except OSError:
                return  # closed
            with self._lock:
                self._conn = conn
                self.connections += 1
            with conn, conn.makefile("rb") as lines:
                try:
                    for raw in lines:
                        with self._lock:
                            self.sim.send(json.loads(raw))
                except OSError:
                    pass
            with self._lock:
                if self._conn is conn:
                    self._conn = None

    def _emit(self, line: bytes) -> None:
        self.inject(line + b"\n")

    def inject(self, raw: bytes) -> None:
        """Write ``raw`` to the driver as it is (dropped while nobody is connected)."""
        with self._lock:
            if self._conn is not None:
                try:
                    self._conn.sendall(raw)
                except OSError:
                    self._conn = None

    def advance(self, dt: float) -> None:
        with self._lock:
            self.sim.advance(dt)

    def running(self) -> str | None:
        with self._lock:
            return None if self.sim.cmd is None else self.sim.cmd["id"]

    def drop(self) -> None:
        """Hang up on the driver (the bridge restarts its server side; the robot carries on)."""
        with self._lock:
            conn, self._conn = self._conn, None
        if conn is not None:
            with contextlib.suppress(OSError):  # the driver may have hung up first
                conn.shutdown(socket.SHUT_RDWR)

    def close(self) -> None:
        self.drop()
        with contextlib.suppress(OSError):
            self._server.shutdown(socket.SHUT_RDWR)  # wakes accept() (close alone does not, on Linux)
        self._server.close()
        self._thread.join(5.0)


class Robot:
    """A driver connected to a :class:`SocketBridge`, with every completion it hands on."""

    def __init__(self, bridge: SocketBridge, callback: Callable[[Completion], None] | None = None) -> None:
        self.bridge = bridge
        self.driver = JsonLineDriver(robot="R1", host="127.0.0.1", port=bridge.port)
        self.got: list[tuple[str, str]] = []
        self._lock = threading.Lock()

        def record(done: Completion) -> None:
            with self._lock:
                self.got.append((done.cmd_id, done.kind))
            if callback is not None:
                callback(done)

        self.driver.on_complete(record)

    def delivered(self) -> list[tuple[str, str]]:
        with self._lock:
            return list(self.got)

    def kind_of(self, cmd_id: str) -> str | None:
        return next((k for c, k in self.delivered() if c == cmd_id), None)

    def until(self, cmd_id: str, advance: bool = True) -> str | None:
        """Run the bridge until ``cmd_id`` completes; its kind, or None after TIMEOUT_S."""
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline:
            kind = self.kind_of(cmd_id)
            if kind is not None:
                return kind
            if advance:
                self.bridge.advance(0.05)
            time.sleep(0.002)
        return None

    def sent(self, cmd_id: str) -> bool:
        """Wait until the bridge runs ``cmd_id``."""
        deadline = time.monotonic() + TIMEOUT_S
        while time.monotonic() < deadline:
            if self.bridge.running() == cmd_id:
                return True
            time.sleep(0.002)
        return False


@pytest.fixture
def bridge() -> Iterator[SocketBridge]:
    b = SocketBridge()
    yield b
    b.close()


@pytest.fixture
def robot(bridge: SocketBridge) -> Iterator[Robot]:
    r = Robot(bridge)
    yield r
    r.driver.close()


STATE = {"x": 0.0, "y": 0.0, "mode": "idle", "t": 1.0, "load": 0}


def _line(obj: object) -> bytes:
    return json.dumps(obj).encode()


def _with(**changes: object) -> bytes:
    return _line({"state": {**STATE, **changes}})


def _without(key: str) -> bytes:
    return _line({"state": {k: v for k, v in STATE.items() if k != key}})


NESTED = b"[" * 30_000 + b"]" * 30_000  # under the line bound: deep, not long
PAD = "a" * (1 << 20)

# (name, line, when it comes: "busy" while c1 runs, "after" once c1 completed, what c1 completes as)
HOSTILE: list[tuple[str, bytes, str, str]] = [
    ("array", b"[1]", "busy", "arrived"),
    ("null", b"null", "busy", "arrived"),
    ("number", b"1", "busy", "arrived"),
    ("string", b'"x"', "busy", "arrived"),
    ("empty object", b"{}", "busy", "arrived"),
    ("state without x", _without("x"), "busy", "arrived"),
    ("state with x a string", _with(x="a"), "busy", "arrived"),
    ("state with x null", _with(x=None), "busy", "arrived"),
    ("state with an unknown mode", _with(mode="flying"), "busy", "arrived"),
    ("state with NaN", b'{"state": {"x": NaN, "y": 0, "mode": "idle", "t": 1}}', "busy", "arrived"),
    ("state with huge numbers", b'{"state": {"x": 1e400, "y": 0, "mode": "idle", "t": 1, "load": '
     + b"9" * 400 + b"}}", "busy", "arrived"),
    ("deeply nested arrays", NESTED, "busy", "arrived"),
    ("invalid UTF-8", b'{"done": "c1\xff\xfe", "kind": "arrived", "t": 1}', "busy", "arrived"),
    ("truncated object", b'{"done": "c1", "kind": "arr', "busy", "arrived"),
    ("empty line", b"", "busy", "arrived"),
    ("whitespace", b" \t  \r", "busy", "arrived"),
    ("1 MiB line", _line({"done": "c1", "kind": "arrived", "t": 1.0, "pad": PAD}), "busy", "arrived"),
    ("completion for an unknown command", _line({"done": "ghost", "kind": "arrived", "t": 1.0}), "busy", "arrived"),
    ("duplicate completion", _line({"done": "c1", "kind": "cancelled", "t": 1.0}), "after", "arrived"),
    # lines that name the command in flight: it is reported rejected rather than left hanging
    ("completion with an unknown kind", _line({"done": "c1", "kind": "exploded", "t": 1.0}), "busy", "rejected"),
    ("completion with Infinity", b'{"done": "c1", "kind": "arrived", "t": Infinity}', "busy", "rejected"),
    ("completion with t null", _line({"done": "c1", "kind": "arrived", "t": None}), "busy", "rejected"),
    ("completion with t a string", _line({"done": "c1", "kind": "arrived", "t": "soon"}), "busy", "rejected"),
]


@pytest.mark.parametrize(("name", "line", "when", "c1"), HOSTILE, ids=[h[0] for h in HOSTILE])
def test_after_a_hostile_line_the_robot_still_completes_its_commands(robot: Robot, bridge: SocketBridge,
                                                                     name: str, line: bytes, when: str, c1: str):
    robot.driver.goto(1.0, 0.0, "c1")
    assert robot.sent("c1")
    if when == "after":
        assert robot.until("c1") == "arrived"
    bridge.inject(line + b"\n")
    assert robot.until("c1") == c1, f"c1 after {name!r}: {robot.delivered()}"
    robot.driver.goto(2.0, 0.0, "c2")
    assert robot.until("c2") == "arrived", f"the robot stopped after {name!r}: {robot.delivered()}"
    # each command completes once, with the first word the driver had; nothing else is handed on
    assert robot.delivered() == [("c1", c1), ("c2", "arrived")]
    state = robot.driver.state()
    assert state is not None and math.isfinite(state.x) and state.x == pytest.approx(2.0)


def test_a_line_that_never_ends_is_discarded_in_bounded_memory(robot: Robot, bridge: SocketBridge):
    """10 MiB without a newline: not buffered (the framer drops it up to its newline), then work goes on."""
    robot.driver.goto(1.0, 0.0, "c1")
    assert robot.sent("c1")
    chunk = b"{" + b"a" * ((64 << 10) - 1)
    tracemalloc.start()
    try:
        base = tracemalloc.get_traced_memory()[0]
        for _ in range(160):  # 10 MiB
            bridge.inject(chunk)
        bridge.inject(b"\n")
        assert robot.until("c1") == "arrived"
        peak = tracemalloc.get_traced_memory()[1] - base
    finally:
        tracemalloc.stop()
    assert peak < 2 << 20, f"reading one endless line took {peak / 2**20:.1f} MiB"
    assert 0 < robot.driver.link.high_water <= MAX_LINE  # type: ignore[attr-defined]
    robot.driver.goto(2.0, 0.0, "c2")
    assert robot.until("c2") == "arrived"
    assert robot.driver.complaints.counts["line too long"] == 1


def test_the_driver_reconnects_when_the_bridge_hangs_up(robot: Robot, bridge: SocketBridge):
    robot.driver.goto(1.0, 0.0, "c1")
    assert robot.sent("c1")
    bridge.drop()
    deadline = time.monotonic() + TIMEOUT_S
    while bridge.connections < 2 and time.monotonic() < deadline:
        time.sleep(0.01)
    assert bridge.connections == 2, "the driver did not reconnect"
    assert robot.until("c1") == "arrived"  # the bridge's word on c1 comes over the new connection
    robot.driver.goto(2.0, 0.0, "c2")
    assert robot.until("c2") == "arrived"


def test_an_exception_in_handing_on_a_completion_is_survived_and_logged_once(bridge: SocketBridge, caplog):
    def explode(done: Completion) -> None:
        raise RuntimeError("the agent's queue is broken")

    robot = Robot(bridge, callback=explode)
    try:
        with caplog.at_level(logging.WARNING, logger="tendernet.agent.drivers"):
            for k, x in enumerate((1.0, 2.0, 3.0)):
                robot.driver.goto(x, 0.0, f"c{k}")
                assert robot.until(f"c{k}") == "arrived"
        assert robot.driver.complaints.counts["error RuntimeError"] == 3
    finally:
        robot.driver.close()
    errors = [r for r in caplog.records if "RuntimeError" in r.getMessage()]
    assert len(errors) == 1, [r.getMessage() for r in caplog.records]


# --- the same lines, in process: what the driver keeps, counts and logs ----------------

class Link:
    """A :class:`~tendernet.agent.drivers.jsonline.Link` the test writes the bridge's lines into."""

    def __init__(self) -> None:
        self.sent: list[dict] = []
        self.read: Callable[[bytes], None] = lambda raw: None

    def send(self, line: dict) -> None:
        self.sent.append(line)

    def on_line(self, callback: Callable[[bytes], None]) -> None:
        self.read = callback

    def close(self) -> None:
        pass


@pytest.mark.parametrize(("name", "line", "when", "c1"), HOSTILE, ids=[h[0] for h in HOSTILE])
def test_a_hostile_line_is_counted_and_changes_nothing_else(name: str, line: bytes, when: str, c1: str):
    link = Link()
    driver = JsonLineDriver(link=link)
    got: list[Completion] = []
    driver.on_complete(got.append)
    link.read(_with(x=5.0))
    driver.goto(1.0, 0.0, "c1")
    if when == "after":
        link.read(_line({"done": "c1", "kind": "arrived", "t": 2.0}))
    before = sum(driver.complaints.counts.values())
    link.read(line)
    assert sum(driver.complaints.counts.values()) == before + 1, driver.complaints.counts
    assert driver.state() is not None and driver.state().x == 5.0  # type: ignore[union-attr]
    kinds = [(c.cmd_id, c.kind) for c in got]
    if c1 == "rejected":
        assert kinds == [("c1", "rejected")] and "unreadable" in got[0].detail
        assert link.sent[-1] == {"op": "stop"}  # the robot does not carry on with what the agent gave up
    else:
        assert kinds == ([("c1", "arrived")] if when == "after" else [])


def test_bad_lines_are_logged_at_a_bounded_rate(caplog):
    link = Link()
    driver = JsonLineDriver(link=link)
    with caplog.at_level(logging.DEBUG, logger="tendernet.agent.drivers"):
        for _ in range(100):
            link.read(b"[1]")
            link.read(b'{"done": "ghost", "kind": "arrived", "t": 1}')
            link.read(b"")
    assert driver.complaints.counts == {"not a bridge line": 100, "unknown command": 100, "blank line": 100}
    messages = [r.getMessage() for r in caplog.records]
    assert len(messages) == 2, messages  # one per kind in the interval; blank lines (keepalives) are not logged
    assert all("\n" not in m for m in messages)  # one line each
    driver.complaints.clock = lambda: time.monotonic() + 3600  # the interval has passed: the next says how many
    link.read(b"[1]")
    assert "99 more" in caplog.records[-1].getMessage()


def test_a_command_the_bridge_could_not_take_is_sent_again_when_repeated():
    class Down(Link):
        def send(self, line: dict) -> None:
            raise ConnectionError("no bridge")

    link = Down()
    driver = JsonLineDriver(link=link)
    driver.goto(1.0, 0.0, "c1")  # does not raise into the agent's loop
    driver.cancel()
    link.send = Link.send.__get__(link)  # type: ignore[method-assign]  # the bridge is back
    driver.goto(1.0, 0.0, "c1")  # the executor's resend, same id
    assert link.sent == [{"op": "goto", "id": "c1", "job": "", "x": 1.0, "y": 0.0}]
    assert driver.complaints.counts["bridge unreachable"] == 2


@pytest.mark.parametrize("size", [1, 2, 3, 7, 64, 4096])
def test_the_framer_cuts_any_chunking_into_the_same_lines(size: int):
    lines = [b"", b"a", b"bc" * 10, b"x" * 100, b"y" * 101, b"z" * 99, b""]
    stream = b"\n".join(lines) + b"\n"
    framer = LineFramer(max_line=100)
    out: list[bytes | None] = []
    for k in range(0, len(stream), size):
        out.extend(framer.feed(stream[k:k + size]))
    # the 101-byte line is dropped, reported once as None where it was
    assert out == [b"", b"a", b"bc" * 10, b"x" * 100, None, b"z" * 99, b""]
    assert framer.high_water <= 100
