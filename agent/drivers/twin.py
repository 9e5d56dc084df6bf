"""The driver for the pymunk twin: drive commands over the bus, state and completions back."""

from __future__ import annotations

import itertools
import threading
from collections.abc import Callable

from tendernet.agent.drivers.base import Completion, DriverState
from tendernet.protocol import keys
from tendernet.protocol.bus import BusLike
from tendernet.protocol.messages import DriveCommand, DriveEvent, DriveState, Msg, WireError, decode, encode


def _decode(payload: bytes) -> Msg | None:
    try:
        return decode(payload)
    except WireError:
        return None  # garbled: the twin repeats states, and completions on a repeated command


class TwinDriver:
    """Talks to ``tendernet world`` for one robot through an open :class:`~tendernet.protocol.bus.Bus`.

    It subscribes to its own state and event keys with callbacks of its own (they only
    store and hand on), so it works beside the agent's event queue or on its own.
    Completions that arrive before :meth:`on_complete` installs a callback are kept and
    handed over then, so none is lost to the start-up race.
    """

    def __init__(self, bus: BusLike, fleet: str, robot: str) -> None:
        self.bus, self.fleet, self.robot = bus, fleet, robot
        self._state: DriverState | None = None
        self._callback: Callable[[Completion], None] | None = None
        self._early: list[Completion] = []
        self._lock = threading.Lock()
        self._ids = itertools.count()
        bus.subscribe(keys.twin_state(fleet, robot), self._on_state)
        bus.subscribe(keys.twin_event(fleet, robot), self._on_event)

    def _on_state(self, key: str, payload: bytes) -> None:
        msg = _decode(payload)
        if isinstance(msg, DriveState) and msg.robot == self.robot and msg.sender == keys.TWIN:
            with self._lock:
                self._state = DriverState(msg.x, msg.y, msg.mode, msg.t, msg.load, msg.soc)

    def _on_event(self, key: str, payload: bytes) -> None:
        msg = _decode(payload)
        if not isinstance(msg, DriveEvent) or msg.robot != self.robot or msg.sender != keys.TWIN:
            return
        done = Completion(msg.cmd_id, msg.kind, msg.t, msg.detail)
        with self._lock:
            callback = self._callback
            if callback is None:
                self._early.append(done)
                return
        callback(done)

    def _send(self, action: str, cmd_id: str, x: float = 0.0, y: float = 0.0, pieces: int = 0,
              job_id: str = "", dwell_s: float | None = None) -> None:
        cmd = DriveCommand(sender=self.robot, msg_id=f"{self.robot}.drv.{next(self._ids)}", robot=self.robot,
                           cmd_id=cmd_id, action=action, x=x, y=y, pieces=pieces,  # type: ignore[arg-type]
                           job_id=job_id[:128], dwell_s=dwell_s)
        self.bus.put(keys.twin_cmd(self.fleet, self.robot), encode(cmd))

    def goto(self, x: float, y: float, cmd_id: str, job_id: str = "") -> None:
        self._send("goto", cmd_id, x, y, job_id=job_id)

    def pick(self, pieces: int, cmd_id: str, job_id: str = "", dwell_s: float | None = None) -> None:
        self._send("pick", cmd_id, pieces=pieces, job_id=job_id, dwell_s=dwell_s)

    def place(self, pieces: int, cmd_id: str, job_id: str = "", dwell_s: float | None = None) -> None:
        self._send("place", cmd_id, pieces=pieces, job_id=job_id, dwell_s=dwell_s)

    def charge(self, cmd_id: str, job_id: str = "") -> None:
        self._send("charge", cmd_id, job_id=job_id)

    def timed_arm(self) -> bool:
        """The twin dwells the time a pick or place command gives (``base.TimedArm``)."""
        return True

    def cancel(self) -> None:
        self._send("cancel", f"cancel.{next(self._ids)}")

    def state(self) -> DriverState | None:
        with self._lock:
            return self._state

    def on_complete(self, callback: Callable[[Completion], None]) -> None:
        with self._lock:
            self._callback, early, self._early = callback, self._early, []
        for done in early:
            callback(done)
