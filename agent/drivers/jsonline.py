"""A real robot's driver: a vendor bridge that speaks JSON lines over TCP.

This is the template docs/twin-and-drivers.md points robot integrators to, and it runs: the tests put
it through the conformance kit (:mod:`tendernet.agent.drivers.conformance`) against a
simulated bridge.  One TCP connection per robot; one JSON object per line.

To the bridge::

    {"op": "goto",  "id": CMD, "job": JOB, "x": 3.0, "y": 4.5}
    {"op": "pick",  "id": CMD, "job": JOB, "pieces": 2}
    {"op": "place", "id": CMD, "job": JOB, "pieces": 2}
    {"op": "stop"}

From the bridge::

    {"state": {"x": 3.0, "y": 4.5, "mode": "idle", "t": 1712.5, "load": 0}}
    {"done": CMD, "kind": "arrived", "t": 1712.5}        # or "done", "cancelled", "rejected"

Choose it in the fleet file, per robot::

    [robots.driver]
    kind = "tendernet.agent.drivers.jsonline:JsonLineDriver"
    options = { host = "10.0.7.21", port = 9000 }

The driver keeps the Driver protocol's promises itself: a command repeated with the same
id is not sent again (its completion is reported again if it already finished), nothing
blocks the agent's loop, and completions are handed on from the reader thread.
"""

from __future__ import annotations

import contextlib
import json
import socket
import threading
from collections.abc import Callable
from typing import Protocol

from tendernet.agent.drivers.base import Completion, DriverState

_KINDS = {"arrived", "done", "cancelled", "rejected"}
_MODES = {"idle", "moving", "dwell"}


class Link(Protocol):
    """A line-oriented connection to the robot's bridge."""

    def send(self, line: dict) -> None: ...

    def on_line(self, callback: Callable[[dict], None]) -> None: ...

    def close(self) -> None: ...


class TcpLink:
    """:class:`Link` over one TCP connection, read by a daemon thread."""

    def __init__(self, host: str, port: int, timeout_s: float = 5.0) -> None:
        self._sock = socket.create_connection((host, port), timeout=timeout_s)
        self._sock.settimeout(None)
        self._callback: Callable[[dict], None] = lambda line: None
        self._lock = threading.Lock()
        threading.Thread(target=self._read, name=f"bridge-{host}:{port}", daemon=True).start()

    def send(self, line: dict) -> None:
        with self._lock:
            self._sock.sendall(json.dumps(line).encode() + b"\n")

    def on_line(self, callback: Callable[[dict], None]) -> None:
        self._callback = callback

    def _read(self) -> None:
        try:
            with self._sock.makefile("rb") as lines:
                for raw in lines:
                    try:
                        self._callback(json.loads(raw))
                    except (ValueError, RecursionError):  # garbled or nested too deep (issue 9)
                        continue  # the bridge repeats its state
        except OSError:
            return  # the connection was reset or closed: no traceback from a daemon thread

    def close(self) -> None:
        # shutdown first: the reader's makefile() holds the socket open past close()
        with contextlib.suppress(OSError):
            self._sock.shutdown(socket.SHUT_RDWR)
        self._sock.close()


class JsonLineDriver:
    """The :class:`~tendernet.agent.drivers.base.Driver` of a robot behind a JSON-lines bridge."""

    def __init__(self, *, robot: str = "", host: str = "127.0.0.1", port: int = 0, link: Link | None = None,
                 **_: object) -> None:
        self.robot = robot
        self.link = link if link is not None else TcpLink(host, port)
        self._lock = threading.Lock()
        self._state: DriverState | None = None
        self._callback: Callable[[Completion], None] = lambda done: None
        self._sent: set[str] = set()  # command ids sent (a repeat is not sent again)
        self._finished: dict[str, Completion] = {}  # and those the robot reported done
        self.link.on_line(self._on_line)

    # --- what the bridge says (the link's thread) ------------------------------------

    def _on_line(self, line: dict) -> None:
        state = line.get("state")
        if isinstance(state, dict) and state.get("mode") in _MODES:
            with self._lock:
                self._state = DriverState(float(state["x"]), float(state["y"]), state["mode"], float(state["t"]),
                                          int(state.get("load", 0)))
            return
        cmd_id, kind = line.get("done"), line.get("kind")
        if isinstance(cmd_id, str) and kind in _KINDS:
            done = Completion(cmd_id, kind, float(line.get("t", 0.0)), str(line.get("detail", "")))
            with self._lock:
                self._finished[cmd_id] = done
            self._callback(done)

    # --- the Driver protocol ----------------------------------------------------------

    def _command(self, line: dict) -> None:
        cmd_id = line["id"]
        with self._lock:
            finished = self._finished.get(cmd_id)
            repeat = cmd_id in self._sent
            self._sent.add(cmd_id)
        if finished is not None:
            self._callback(finished)  # already done: say so again
        elif not repeat:
            self.link.send(line)

    def goto(self, x: float, y: float, cmd_id: str, job_id: str = "") -> None:
        self._command({"op": "goto", "id": cmd_id, "job": job_id, "x": x, "y": y})

    def pick(self, pieces: int, cmd_id: str, job_id: str = "") -> None:
        self._command({"op": "pick", "id": cmd_id, "job": job_id, "pieces": pieces})

    def place(self, pieces: int, cmd_id: str, job_id: str = "") -> None:
        self._command({"op": "place", "id": cmd_id, "job": job_id, "pieces": pieces})

    def cancel(self) -> None:
        self.link.send({"op": "stop"})

    def state(self) -> DriverState | None:
        with self._lock:
            return self._state

    def on_complete(self, callback: Callable[[Completion], None]) -> None:
        self._callback = callback

    def close(self) -> None:
        self.link.close()
