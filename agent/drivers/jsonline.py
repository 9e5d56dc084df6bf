"""A real robot's driver: a vendor bridge that speaks JSON lines over TCP.

This is the template docs/twin-and-drivers.md points robot integrators to, and it runs: the tests put
it through the conformance kit (:mod:`tendernet.agent.drivers.conformance`) against a
simulated bridge.  One TCP connection per robot; one JSON object per line.

To the bridge::

    {"op": "goto",  "id": CMD, "job": JOB, "x": 3.0, "y": 4.5}
    {"op": "pick",  "id": CMD, "job": JOB, "pieces": 2}
    {"op": "place", "id": CMD, "job": JOB, "pieces": 2}
    {"op": "stop"}

From the bridge (:class:`BridgeLine`; keys it does not name are ignored)::

    {"state": {"x": 3.0, "y": 4.5, "mode": "idle", "t": 1712.5, "load": 0}}
    {"done": CMD, "kind": "arrived", "t": 1712.5}        # or "done", "cancelled", "rejected"

Choose it in the fleet file, per robot::

    [robots.driver]
    kind = "tendernet.agent.drivers.jsonline:JsonLineDriver"
    options = { host = "10.0.7.21", port = 9000 }

The driver keeps the Driver protocol's promises itself: a command repeated with the same
id is not sent again (its completion is reported again if it already finished), nothing
blocks the agent's loop, and completions are handed on from the reader thread.

What the bridge says is not trusted to be well formed (authority issue, finding 7).  A
line longer than :data:`MAX_LINE` is dropped up to its newline without being held; every
other line is decoded into :class:`BridgeLine` (finite numbers in range, a known mode and
kind) or refused.  A refused line changes nothing; it is counted in
``driver.complaints.counts`` and logged, one line, at most once per :data:`LOG_EVERY_S` for
its kind; if it names a command in flight (``"done": CMD``), that command completes
``rejected`` and the robot is told to stop, so the agent is not left waiting on it.  A
completion for a command not sent, or one already complete, is not handed on (the first
word stands).  An exception while handling a line is caught, counted and logged once per
exception type; the reader goes on with the next line, and when the bridge hangs up it
reconnects (:data:`RECONNECT_S`).
"""

from __future__ import annotations

import contextlib
import json
import logging
import socket
import threading
import time
from collections import Counter
from collections.abc import Callable
from typing import Annotated, Literal, Protocol

import msgspec

from tendernet.agent.drivers.base import Completion, DriverState

log = logging.getLogger("tendernet.agent.drivers.jsonline")

MAX_LINE = 64 * 1024  # bytes in one line from the bridge, its newline not counted
LOG_EVERY_S = 10.0  # each kind of bad input is logged at most once per this interval (all are counted)
RECONNECT_S = (0.1, 5.0)  # after the bridge hangs up: the first wait before reconnecting, doubling up to the second
MAX_DETAIL = 200  # characters of a completion's detail kept, and of a complaint's


# --- what the bridge may say ---------------------------------------------------------------

Metres = Annotated[float, msgspec.Meta(ge=-1e6, le=1e6)]
Seconds = Annotated[float, msgspec.Meta(ge=-1e12, le=1e12)]  # JSON has no NaN or Infinity; 1e400 is out of range
Pieces = Annotated[int, msgspec.Meta(ge=0, le=1_000_000)]


class BridgeState(msgspec.Struct, frozen=True):
    x: Metres
    y: Metres
    mode: Literal["idle", "moving", "dwell"]
    t: Seconds
    load: Pieces = 0


class BridgeLine(msgspec.Struct, frozen=True):
    """One line from the bridge: a state (``state``) or a completion (``done``, ``kind``), never both."""

    state: BridgeState | None = None
    done: str | None = None  # the command id
    kind: Literal["arrived", "done", "cancelled", "rejected"] | None = None
    t: Seconds = 0.0
    detail: str = ""


_LINE = msgspec.json.Decoder(BridgeLine)


def _named_command(raw: bytes) -> str | None:
    """The command a refused line names as ``"done"``, if it parses at all (leniently: NaN and Infinity too)."""
    try:
        obj = json.loads(raw)
    except (ValueError, RecursionError):
        return None
    cmd_id = obj.get("done") if isinstance(obj, dict) else None
    return cmd_id if isinstance(cmd_id, str) else None


def _one_line(text: str | bytes) -> str:
    """``text`` shortened and escaped (no newline or control character reaches the log)."""
    short = text[:MAX_DETAIL]
    shown = repr(short) if isinstance(short, bytes) else repr(short)[1:-1]
    return shown + ("..." if len(text) > MAX_DETAIL else "")


class Complaints:
    """What went wrong with a bridge, counted by kind in :attr:`counts`; each kind is logged at
    most once per ``every_s`` (the next log line says how many were not), an exception type once."""

    def __init__(self, robot: str, every_s: float = LOG_EVERY_S, clock: Callable[[], float] = time.monotonic) -> None:
        self.robot, self.every_s, self.clock = robot, every_s, clock
        self.counts: Counter[str] = Counter()
        self._logged: dict[str, tuple[float, int]] = {}  # kind -> (when last logged, its count then)
        self._lock = threading.Lock()

    def __call__(self, kind: str, detail: str, level: int = logging.WARNING, quiet: bool = False) -> None:
        with self._lock:
            self.counts[kind] += 1
            now, last = self.clock(), self._logged.get(kind)
            if quiet or (last is not None and now - last[0] < self.every_s):
                return
            self._logged[kind] = (now, self.counts[kind])
            more = 0 if last is None else self.counts[kind] - last[1] - 1
        log.log(level, "robot %s: bridge: %s: %s%s", self.robot, kind, detail, f" ({more} more since)" if more else "")

    def error(self, exc: Exception) -> None:
        kind = f"error {type(exc).__name__}"
        with self._lock:
            first = kind not in self.counts
            self.counts[kind] += 1
        if first:
            log.error("robot %s: bridge: handling a line failed (%s: %s); the reader goes on (logged once, "
                      "counted in complaints.counts[%r])", self.robot, type(exc).__name__, _one_line(str(exc)), kind,
                      exc_info=exc)


# --- the connection --------------------------------------------------------------------

class Link(Protocol):
    """A line-oriented connection to the robot's bridge: ``on_line``'s callback gets each line's bytes,
    without its newline."""

    def send(self, line: dict) -> None: ...

    def on_line(self, callback: Callable[[bytes], None]) -> None: ...

    def close(self) -> None: ...


class LineFramer:
    """Cuts a byte stream into lines of at most ``max_line`` bytes.

    A longer line is never held: it is dropped up to its newline and reported as one None in
    its place, so the framer holds at most ``max_line`` bytes (``high_water``: the most it has).
    """

    def __init__(self, max_line: int = MAX_LINE) -> None:
        self.max_line = max_line
        self.high_water = 0
        self._buf = bytearray()
        self._dropping = False  # inside a line too long

    def reset(self) -> None:
        self._buf.clear()
        self._dropping = False

    def feed(self, chunk: bytes) -> list[bytes | None]:
        out: list[bytes | None] = []
        start = 0
        while True:
            end = chunk.find(b"\n", start)
            piece = chunk[start:] if end < 0 else chunk[start:end]
            if not self._dropping:
                if len(self._buf) + len(piece) > self.max_line:
                    self._buf.clear()
                    self._dropping = True
                    out.append(None)
                else:
                    self._buf += piece
                    self.high_water = max(self.high_water, len(self._buf))
            if end < 0:
                return out
            if not self._dropping:
                out.append(bytes(self._buf))
            self._buf.clear()
            self._dropping = False
            start = end + 1


class TcpLink:
    """:class:`Link` over TCP, read by a daemon thread that reconnects when the bridge hangs up.

    The first connection is made here (an unreachable bridge is an error at start); after a
    drop, :meth:`send` raises :class:`ConnectionError` until the reader has reconnected.
    """

    def __init__(self, host: str, port: int, timeout_s: float = 5.0, *, max_line: int = MAX_LINE,
                 complaints: Complaints | None = None, reconnect_s: tuple[float, float] = RECONNECT_S) -> None:
        self.host, self.port, self.timeout_s, self.reconnect_s = host, port, timeout_s, reconnect_s
        self.complaints = complaints if complaints is not None else Complaints(f"{host}:{port}")
        self._framer = LineFramer(max_line)
        self._callback: Callable[[bytes], None] = lambda raw: None
        self._lock = threading.Lock()  # the socket: one sender at a time, and its replacement
        self._closed = threading.Event()
        self._sock: socket.socket | None = self._connect()
        threading.Thread(target=self._run, name=f"bridge-{host}:{port}", daemon=True).start()

    @property
    def high_water(self) -> int:
        """The most bytes of one unfinished line held so far (at most ``max_line``)."""
        return self._framer.high_water

    def _connect(self) -> socket.socket:
        sock = socket.create_connection((self.host, self.port), timeout=self.timeout_s)
        sock.settimeout(None)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_KEEPALIVE, 1)  # a bridge that vanished is noticed
        return sock

    def send(self, line: dict) -> None:
        data = json.dumps(line).encode() + b"\n"
        with self._lock:
            if self._sock is None:
                raise ConnectionError(f"not connected to the bridge at {self.host}:{self.port}")
            self._sock.sendall(data)

    def on_line(self, callback: Callable[[bytes], None]) -> None:
        self._callback = callback

    def _run(self) -> None:
        sock, wait = self._sock, self.reconnect_s[0]
        while not self._closed.is_set():
            if sock is None:
                try:
                    sock = self._connect()
                except OSError as exc:
                    self.complaints("reconnect failed", f"{self.host}:{self.port}: {exc}; again in {wait:g} s")
                    self._closed.wait(wait)
                    wait = min(2 * wait, self.reconnect_s[1])
                    continue
                with self._lock:
                    if self._closed.is_set():
                        sock.close()
                        return
                    self._sock = sock
                log.info("robot %s: bridge: reconnected to %s:%s", self.complaints.robot, self.host, self.port)
            try:
                heard = self._read(sock)
            except Exception as exc:  # a bug of ours: counted, and the connection started afresh
                self.complaints.error(exc)
                heard = False
            with self._lock:
                self._sock = None
            with contextlib.suppress(OSError):
                sock.close()
            sock = None
            if self._closed.is_set():
                return
            self.complaints("connection lost", f"{self.host}:{self.port} hung up; reconnecting")
            if heard:
                wait = self.reconnect_s[0]  # it was a working connection: try again soon
            self._closed.wait(wait)
            wait = min(2 * wait, self.reconnect_s[1])

    def _read(self, sock: socket.socket) -> bool:
        """Hand on the lines ``sock`` brings until it closes; whether it brought any."""
        heard = False
        self._framer.reset()  # nothing of the last connection's unfinished line
        while True:
            try:
                chunk = sock.recv(65536)
            except OSError:
                return heard  # reset, or closed by close()
            if not chunk:
                return heard
            for raw in self._framer.feed(chunk):
                heard = True
                if raw is None:
                    self.complaints("line too long", f"more than {self._framer.max_line} bytes; dropped up to "
                                    "its newline")
                    continue
                try:
                    self._callback(raw)
                except Exception as exc:  # the callback's own: the next line is read all the same
                    self.complaints.error(exc)

    def close(self) -> None:
        self._closed.set()
        with self._lock:
            sock, self._sock = self._sock, None
        if sock is not None:
            # shutdown first: it wakes the reader blocked in recv() on this socket
            with contextlib.suppress(OSError):
                sock.shutdown(socket.SHUT_RDWR)
            sock.close()


# --- the driver ------------------------------------------------------------------------

class JsonLineDriver:
    """The :class:`~tendernet.agent.drivers.base.Driver` of a robot behind a JSON-lines bridge."""

    def __init__(self, *, robot: str = "", host: str = "127.0.0.1", port: int = 0, link: Link | None = None,
                 max_line: int = MAX_LINE, **_: object) -> None:
        self.robot = robot
        self.max_line = max_line
        self.complaints = Complaints(robot or f"{host}:{port}")
        self.link = link if link is not None else TcpLink(host, port, max_line=max_line, complaints=self.complaints)
        self._lock = threading.Lock()
        self._state: DriverState | None = None
        self._callback: Callable[[Completion], None] = lambda done: None
        self._sent: set[str] = set()  # command ids sent (a repeat is not sent again)
        self._finished: dict[str, Completion] = {}  # and those the robot reported done
        self.link.on_line(self._on_line)

    # --- what the bridge says (the link's thread) ------------------------------------

    def _on_line(self, raw: bytes) -> None:
        try:
            self._read(raw)
        except Exception as exc:  # e.g. the agent's callback failed: that line is lost, not the reader
            self.complaints.error(exc)

    def _read(self, raw: bytes) -> None:
        if len(raw) > self.max_line:
            self.complaints("line too long", f"{len(raw)} bytes, more than {self.max_line}")
            return
        if not raw.strip():
            self.complaints("blank line", "", quiet=True)  # a keepalive, perhaps: counted, not logged
            return
        try:
            line = _LINE.decode(raw)
        except msgspec.ValidationError as exc:
            self._refuse(raw, "not a bridge line", str(exc))
            return
        except (msgspec.DecodeError, RecursionError) as exc:
            self._refuse(raw, "malformed JSON", str(exc) if isinstance(exc, msgspec.DecodeError) else "nested too deep")
            return
        if line.state is not None and line.done is None:
            s = line.state
            with self._lock:
                self._state = DriverState(s.x, s.y, s.mode, s.t, s.load)
        elif line.done is not None and line.kind is not None and line.state is None:
            self._complete(Completion(line.done, line.kind, line.t, line.detail[:MAX_DETAIL]))
        else:
            self._refuse(raw, "not a bridge line", "neither a state nor a completion")

    def _complete(self, done: Completion) -> None:
        with self._lock:
            unknown, first = done.cmd_id not in self._sent, self._finished.get(done.cmd_id)
            if not unknown and first is None:
                self._finished[done.cmd_id] = done
        if unknown:
            self.complaints("unknown command", f"{done.kind} for {_one_line(done.cmd_id)}, which was not sent")
        elif first is not None:  # the protocol lets a bridge repeat itself: the first word stands
            self.complaints("duplicate completion", f"{done.kind} for {_one_line(done.cmd_id)}, already "
                            f"{first.kind}", level=logging.INFO)
        else:
            self._callback(done)

    def _refuse(self, raw: bytes, kind: str, why: str) -> None:
        """A line that is not a :class:`BridgeLine`: counted and logged; rejects the command it names."""
        self.complaints(kind, f"{_one_line(why)}: {len(raw)} bytes {_one_line(raw)}")
        cmd_id = _named_command(raw)
        with self._lock:
            if cmd_id is None or cmd_id not in self._sent or cmd_id in self._finished:
                return
            t = 0.0 if self._state is None else self._state.t
            done = Completion(cmd_id, "rejected", t, f"the bridge's line on it was unreadable: {why}"[:MAX_DETAIL])
            self._finished[cmd_id] = done
        self._send({"op": "stop"})  # first: the robot stops before the agent hears and sends what is next
        self._callback(done)

    # --- the Driver protocol ----------------------------------------------------------

    def _send(self, line: dict) -> bool:
        try:
            self.link.send(line)
        except OSError as exc:  # the bridge is away (TcpLink reconnects by itself)
            self.complaints("bridge unreachable", f"{line['op']} not sent: {_one_line(str(exc))}")
            return False
        return True

    def _command(self, line: dict) -> None:
        cmd_id = line["id"]
        with self._lock:
            finished = self._finished.get(cmd_id)
            repeat = cmd_id in self._sent
            self._sent.add(cmd_id)
        if finished is not None:
            self._callback(finished)  # already done: say so again
        elif not repeat and not self._send(line):
            with self._lock:
                self._sent.discard(cmd_id)  # not sent after all: the executor's resend tries again

    def goto(self, x: float, y: float, cmd_id: str, job_id: str = "") -> None:
        self._command({"op": "goto", "id": cmd_id, "job": job_id, "x": x, "y": y})

    def pick(self, pieces: int, cmd_id: str, job_id: str = "") -> None:
        self._command({"op": "pick", "id": cmd_id, "job": job_id, "pieces": pieces})

    def place(self, pieces: int, cmd_id: str, job_id: str = "") -> None:
        self._command({"op": "place", "id": cmd_id, "job": job_id, "pieces": pieces})

    def cancel(self) -> None:
        self._send({"op": "stop"})

    def state(self) -> DriverState | None:
        with self._lock:
            return self._state

    def on_complete(self, callback: Callable[[Completion], None]) -> None:
        self._callback = callback

    def close(self) -> None:
        self.link.close()
