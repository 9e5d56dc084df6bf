"""The bodies' batteries in the pymunk world: state of charge, its drain per physics step, the chargers.

One job: the ground-truth charge of every body (rows ``k``, the world's order), for a fleet
with ``[battery]``.  Each body draws what it does now (:func:`tendernet.protocol.energy.drain_per_s`:
driving empty or loaded, the arm working, standing idle), set whenever its mode or load
changes, and is drained by it every physics step; bounds are checked on control ticks, so
the state of charge is read through :meth:`Batteries.soc_of`, clamped to 0..1.  A body at 0
is reported to the world, which stops it.  A charger point of a charging zone
(:mod:`tendernet.protocol.chargers`) takes one robot at a time; charging draws a negative
rate to full.  The world counts pieces, not kilograms: a loaded body is taken to carry
:data:`PIECE_KG` per piece (the goods weigh 0.1-3.5 kg), which against Table 7's 300 kg
changes the draw by well under 1 %.

It knows nothing of commands or motion: the world (:mod:`tendernet.sim2d.world`) says
what each body does and turns an empty battery into a stop and an event.
"""

from __future__ import annotations

import math

import numpy as np

from tendernet.protocol.chargers import CHARGER_TOL_M
from tendernet.protocol.energy import BatterySettings, charge_time_s, drain_per_s

PIECE_KG = 1.8  # the mass of one piece on board, for the battery's draw (the goods: 0.1-3.5 kg)


class Batteries:
    """State of charge of ``n`` bodies drained in physics steps of ``dt``; ``settings`` None: no battery
    (every body stays full and draws nothing)."""

    def __init__(self, settings: BatterySettings | None, n: int, dt: float,
                 chargers: list[tuple[float, float]]) -> None:
        self.settings, self.dt, self.chargers = settings, dt, chargers
        self.charging: dict[int, str] = {}  # charger -> the robot charging there
        self.at = [-1] * n  # the charger each body is charging at (-1: none)
        self.soc = np.full(n, settings.initial if settings is not None else 1.0)
        self.soc_min = self.soc.copy()
        self.used = np.zeros(n)  # fraction of a full charge drawn (charging not counted)
        self.rate = np.zeros(n)  # drain per second now (negative while charging)
        self._step_drain = np.zeros(n)  # ... per physics step
        self._step_used = np.zeros(n)  # ... of it drawn (not charging)

    def set_rate(self, k: int, mode: str, dwell_kind: str, load: int, empty: bool) -> None:
        """Body ``k``'s draw for what it does now (``mode`` idle, moving or dwell, the dwell's kind)."""
        b = self.settings
        if b is None:
            return
        if empty and not (mode == "dwell" and dwell_kind == "charge"):
            rate = 0.0
        elif mode == "moving":
            rate = drain_per_s(b, "drive", load * PIECE_KG)
        elif mode == "dwell":
            rate = drain_per_s(b, "charge" if dwell_kind == "charge" else "arm")
        else:
            rate = drain_per_s(b, "idle")
        self.rate[k] = rate
        self._step_drain[k] = rate * self.dt
        self._step_used[k] = max(rate, 0.0) * self.dt

    def drain(self, check: bool) -> list[int]:
        """One physics step of every battery; with ``check`` (a control tick) the bounds are applied
        and the bodies drawing that reached 0 are returned (pinned at 0: the world stops them)."""
        soc = self.soc
        soc -= self._step_drain
        self.used += self._step_used
        if not check:
            return []
        np.minimum(soc, 1.0, out=soc)
        empty: list[int] = []
        if soc.min() <= 0.0:
            empty = np.nonzero((soc <= 0.0) & (self.rate > 0.0))[0].tolist()
            soc[empty] = 0.0
            np.maximum(soc, 0.0, out=soc)
        np.minimum(self.soc_min, soc, out=self.soc_min)
        return empty

    def soc_of(self, k: int) -> float | None:
        return None if self.settings is None else min(max(float(self.soc[k]), 0.0), 1.0)

    def charger_at(self, x: float, y: float) -> int:
        """The charger point at (x, y) (within CHARGER_TOL_M), or -1."""
        for i, (cx, cy) in enumerate(self.chargers):
            if math.hypot(cx - x, cy - y) <= CHARGER_TOL_M:
                return i
        return -1

    def plug(self, robot: str, k: int, x: float, y: float) -> tuple[int, float, float]:
        """Body ``k`` (``robot``) at (x, y) takes the charger there: (the charger, its state of charge,
        the seconds to full).  Refused (ValueError) without a battery, away from a charger, or at a
        charger another robot is charging at."""
        if self.settings is None:
            raise ValueError("this fleet has no battery")
        i = self.charger_at(x, y)
        if i < 0:
            raise ValueError(f"{robot} is not at a charger ({x:.2f}, {y:.2f})")
        other = self.charging.get(i)
        if other is not None and other != robot:
            raise ValueError(f"charger {i} is occupied by {other}")
        self.leave(k)
        self.at[k], self.charging[i] = i, robot
        soc = float(self.soc[k])
        return i, soc, charge_time_s(self.settings, soc)

    def leave(self, k: int) -> None:
        """Body ``k`` no longer charges (the charger is free for another)."""
        i = self.at[k]
        if i >= 0:
            self.charging.pop(i, None)
            self.at[k] = -1
