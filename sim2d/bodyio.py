"""Reading and writing many pymunk bodies at once: positions, velocities, control velocities.

One Python call per body and attribute costs about a microsecond each, which at 50 robots
was most of a control step.  ``pymunk.batch`` (pymunk >= 7) copies every body of a space
into one buffer; where it is missing the same interface loops over the bodies.  The batch
write sets the velocity of *every* body in the space, so a write always carries the
dynamic bodies' velocities as just read: nothing has stepped in between, so they are
unchanged and only the kinematic control bodies get new values.
"""

from __future__ import annotations

import numpy as np
import pymunk

try:  # experimental in pymunk 7; optional
    import pymunk.batch as _batch
except ImportError:  # pragma: no cover - pymunk 6
    _batch = None  # type: ignore[assignment]


class BodyIO:
    """Positions and velocities of robot bodies ``bodies[k]``; control velocities of ``controls[k]``."""

    def __init__(self, space: pymunk.Space, bodies: list[pymunk.Body], controls: list[pymunk.Body]) -> None:
        self.space, self.bodies, self.controls = space, bodies, controls
        self.n = len(bodies)
        self._batch = _batch is not None and self.n > 0
        if self._batch:
            self._fields = _batch.BodyFields.BODY_ID | _batch.BodyFields.POSITION | _batch.BodyFields.VELOCITY
            lay = _batch.get_body_layout(self._fields)
            self._stride = lay.float_stride
            self._pos_at = lay[_batch.BodyFields.POSITION][0]
            self._vel_at = lay[_batch.BodyFields.VELOCITY][0]
            self._buf = _batch.Buffer()
            self._out = _batch.Buffer()
            self._index()

    def _index(self) -> None:
        """Rows of the space's body order that hold each robot body and control body."""
        self._buf.clear()
        _batch.get_space_bodies(self.space, _batch.BodyFields.BODY_ID, self._buf)
        ids = np.frombuffer(self._buf.int_buf(), dtype=np.uintp)
        row = {int(i): k for k, i in enumerate(ids)}
        self._rows = len(ids)
        self._body_rows = np.array([row[b.id] for b in self.bodies], dtype=np.intp)
        self._ctrl_rows = np.array([row[c.id] for c in self.controls], dtype=np.intp)
        self._all = np.zeros((self._rows, 2))

    def read(self) -> tuple[np.ndarray, np.ndarray]:
        """(positions (n, 2), velocities (n, 2)) of the robot bodies."""
        if not self._batch:
            pos = np.array([tuple(b.position) for b in self.bodies], dtype=np.float64).reshape(-1, 2)
            vel = np.array([tuple(b.velocity) for b in self.bodies], dtype=np.float64).reshape(-1, 2)
            return pos, vel
        self._buf.clear()
        _batch.get_space_bodies(self.space, self._fields, self._buf)
        data = np.frombuffer(self._buf.float_buf(), dtype=np.float64).reshape(-1, self._stride)
        if len(data) != self._rows:  # someone added a body: the row map is stale
            self._index()
            return self.read()
        self._all = data[:, self._vel_at : self._vel_at + 2].copy()
        rows = self._body_rows
        return data[rows, self._pos_at : self._pos_at + 2].copy(), self._all[rows].copy()

    def write_controls(self, velocity: np.ndarray) -> None:
        """Set every control body's velocity; call right after :meth:`read`, before any step."""
        if not self._batch:
            for c, v in zip(self.controls, velocity, strict=True):
                c.velocity = (float(v[0]), float(v[1]))
            return
        out = self._all
        out[self._ctrl_rows] = velocity
        self._out.set_float_buf(np.ascontiguousarray(out).tobytes())
        _batch.set_space_bodies(self.space, _batch.BodyFields.VELOCITY, self._out)
