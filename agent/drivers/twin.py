"""The driver for the pymunk twin: drive commands over Zenoh, state and completions back."""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable

from tendernet.agent.drivers.base import Completion, DriverState
from tendernet.agent.runtime.transport import Transport
from tendernet.protocol import keys
from tendernet.protocol.messages import DriveCommand, DriveEvent, DriveState, WireError, decode, encode


class TwinDriver:
    """Talks to ``tendernet world`` for one robot through an open :class:`Transport`.

    It subscribes to its own state and event keys with callbacks of its own (they only
    store and hand on), so it works beside the agent's event queue or on its own.
    """

    def __init__(self, transport: Transport, fleet: str, robot: str) -> None:
        self.transport, self.fleet, self.robot = transport, fleet, robot
        self._state: DriverState | None = None
        self._callback: Callable[[Completion], None] = lambda c: None
        self._lock = threading.Lock()
        self._ids = itertools.count()
        session = transport._s
        self._subs = [session.declare_subscriber(keys.twin_state(fleet, robot), self._on_state),
                      session.declare_subscriber(keys.twin_event(fleet, robot), self._on_event)]

    @staticmethod
    def _decode(sample):
        try:
            return decode(sample.payload.to_bytes())
        except WireError:
            return None  # garbled: the twin repeats states, and completions on a repeated command

    def _on_state(self, sample) -> None:
        msg = self._decode(sample)
        if isinstance(msg, DriveState):
            with self._lock:
                self._state = DriverState(msg.x, msg.y, msg.mode, msg.t, msg.load)

    def _on_event(self, sample) -> None:
        msg = self._decode(sample)
        if isinstance(msg, DriveEvent):
            self._callback(Completion(msg.cmd_id, msg.kind, msg.t, msg.detail))

    def _send(self, action: str, cmd_id: str, x: float = 0.0, y: float = 0.0, pieces: int = 0) -> None:
        cmd = DriveCommand(sender=self.robot, msg_id=f"{self.robot}.drv.{next(self._ids)}", robot=self.robot,
                           cmd_id=cmd_id, action=action, x=x, y=y, pieces=pieces)  # type: ignore[arg-type]
        self.transport.put(keys.twin_cmd(self.fleet, self.robot), encode(cmd))

    def goto(self, x: float, y: float, cmd_id: str) -> None:
        self._send("goto", cmd_id, x, y)

    def pick(self, pieces: int, cmd_id: str) -> None:
        self._send("pick", cmd_id, pieces=pieces)

    def place(self, pieces: int, cmd_id: str) -> None:
        self._send("place", cmd_id, pieces=pieces)

    def cancel(self) -> None:
        self._send("cancel", f"cancel.{next(self._ids)}")

    def state(self) -> DriverState | None:
        with self._lock:
            return self._state

    def on_complete(self, callback: Callable[[Completion], None]) -> None:
        self._callback = callback

    def close(self) -> None:
        for sub in self._subs:
            sub.undeclare()
        self._subs = []
