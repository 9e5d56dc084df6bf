"""A robot's battery as its roles see it: the bidder's reserve rule and the trip to a charger.

* :class:`BatteryGuard` (the bidder asks it before it bids): a robot bids for a job only
  if its whole list with that job (the queued jobs and the new one, the route the bidder
  priced, with the travel costs it prices with) leaves it at or above ``reserve``
  (:func:`tendernet.protocol.energy.job_energy`).  Conservative on purpose: every metre
  is taken at the loaded speed and the loaded draw of the heaviest job, the arm's dwell at
  the arm's draw, and the arm at its slowest: the larger of the job's dwell and
  :data:`ARM_MAX_S_PER_PIECE` for every piece picked and every piece placed (a
  catalogue's place time can be shorter than what the body takes); then the drive from
  the farthest job end to its nearest charger (straight line, x :data:`HOME_DETOUR`), and
  all of it x :data:`MARGIN` (acceleration, waits in traffic).  ``reserve`` stays a
  reserve.  A robot on its way to a charger or charging does not bid at all.
* :class:`Recharger` (the executor runs it): a robot with nothing to execute and a state of
  charge below ``low`` (:func:`should_charge`), or one that refused a job for its battery
  since it last charged (above ``low`` but too low for the work on offer: without this it
  would stand idle for ever), drives to the nearest charger point of the
  charging zone (``protocol/chargers.py``), charges to full and goes back to work.  A free
  charger comes first (one no other robot announces it stands at), its home charger (the
  one it starts at, as in ``paper-warehouse``: one charger per robot) first among them, so
  robots do not queue at one charger.  A robot with nothing to do stays where it is (also
  on a charger after charging: driving off to somewhere would be a guess at where the next
  job is); the others see it there and charge elsewhere.  Which charger is free is the twin's
  physical fact: a charge refused there (occupied) sends the robot to the next nearest;
  when every one refused, it tries again after :data:`RETRY_S`.

Jobs and charging: the robot **keeps holding its queued contracts while it charges**
(no re-tendering).  It only leaves when its list is empty, it bids for nothing while away,
and a contract that reaches it meanwhile (the tenderer's improvement step) waits in its
list and is executed once the battery is full; so no job is lost, and none is done twice.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Literal

from tendernet.agent.drivers.base import Completion, DriverState
from tendernet.agent.planning.jobs import job_dwell, job_end
from tendernet.protocol.energy import BatterySettings, can_afford, job_energy
from tendernet.protocol.messages import JobSpec

PAYLOAD = "payload_kg"  # a job's goods mass (agent/warehouse/jobs.py)
RESEND_S = 2.0  # a charging command with no word back is sent again (same id)
RETRY_S = 5.0  # every charger refused: look again after this long
FULL_ENOUGH = 0.95  # a robot refused work for its battery charges only below this
HOME_TOL_M = 1.0  # a robot starting this close to a charger has it as its home charger
MARGIN = 1.2  # the estimate's safety factor: bodies accelerate, turn and wait for each other
HOME_DETOUR = 1.5  # a path around shelves is up to this much longer than the straight line
ARM_MAX_S_PER_PIECE = 8.0  # the paper's arm: 5-8 s per piece; the estimate takes the slowest


def arm_s(job: JobSpec) -> float:
    """The arm's time for ``job``, at the slowest: its dwell, or 8 s per piece picked and per piece placed."""
    picks = job.pieces + sum(s.pieces for s in job.stops[:-1]) if job.stops else job.pieces
    pieces = 2 * picks if job.stops else picks
    return max(job_dwell(job.service_s, job.stops), ARM_MAX_S_PER_PIECE * pieces)


def list_energy(settings: BatterySettings, route_m: float, jobs: Sequence[JobSpec], drive_speed: float) -> float:
    """Fraction of a full charge a list of route length ``route_m`` with ``jobs`` costs (conservative)."""
    load = max((float(j.requires.get(PAYLOAD, 0.0)) for j in jobs), default=0.0)
    arm = sum(arm_s(j) for j in jobs)
    return job_energy(settings, 0.0, max(route_m, 0.0) / max(drive_speed, 1e-6), arm, load)


def should_charge(settings: BatterySettings, soc: float | None, idle: bool) -> bool:
    """A robot with nothing to execute goes to charge below ``low``."""
    return idle and soc is not None and soc < settings.low


def charger_order(chargers: Sequence[tuple[float, float]], at: tuple[float, float],
                  home: tuple[float, float] | None = None,
                  taken: Sequence[tuple[float, float]] = ()) -> list[int]:
    """Charger indices in the order to try them: the free ones first, the robot's home charger
    first among them (the one it starts at, if it starts at one), then the nearest first
    (straight line); last the chargers another robot stands at (``taken``: where the others
    announce they are; within :data:`HOME_TOL_M` of a charger), in the same order.  An idle robot
    stays where it is, on a charger too after charging, so a charger may be taken by a robot
    that is not charging: going there first would only be refused by the twin (or meet the
    robot parked on it)."""
    order = sorted(range(len(chargers)), key=lambda i: (math.dist(chargers[i], at), i))
    if home is not None and order:
        h = min(order, key=lambda i: math.dist(chargers[i], home))
        if math.dist(chargers[h], home) <= HOME_TOL_M:
            order = [h, *[i for i in order if i != h]]
    busy = {i for i in order if any(math.dist(chargers[i], p) <= HOME_TOL_M for p in taken)}
    return [i for i in order if i not in busy] + [i for i in order if i in busy]


@dataclass
class BatteryGuard:
    settings: BatterySettings
    soc: Callable[[], float | None]  # the body's state of charge now (None: not known yet)
    drive_speed: float  # m/s to time the route with (the loaded speed: conservative)
    away: Callable[[], bool] = lambda: False  # on its way to a charger, or charging
    chargers: Sequence[tuple[float, float]] = ()  # the way home from the last job is counted too
    starved: bool = False  # refused a job for its battery since it last charged

    def affords(self, route_m: float, jobs: Sequence[JobSpec]) -> bool:
        if self.away():
            return False
        soc = self.soc()
        if soc is None:
            return True
        ok = can_afford(self.settings, soc, self.estimate(route_m, jobs))
        self.starved |= not ok
        return ok

    def beyond_full(self, job: JobSpec, internal_m: float) -> bool:
        """Whether ``job`` needs more than a full charge: even from the charger nearest its first
        pick (straight line x :data:`HOME_DETOUR`), on a full battery, the job and the drive home
        after it (:meth:`estimate`) would end below ``reserve``.  Such a job is never worth
        charging for: the bidder says so and the tenderer reports it unassignable for this robot
        (it used to be declined round after round, silently, for ever)."""
        approach = min((math.dist(job.at, c) for c in self.chargers), default=0.0) * HOME_DETOUR
        return not can_afford(self.settings, 1.0, self.estimate(approach + internal_m, [job]))

    def estimate(self, route_m: float, jobs: Sequence[JobSpec]) -> float:
        """The list's energy (:func:`list_energy`), the drive home after it, the margin."""
        home = 0.0
        if self.chargers and jobs:
            home = max(min(math.dist(job_end(j.at, j.stops), c) for c in self.chargers) for j in jobs) * HOME_DETOUR
        return MARGIN * list_energy(self.settings, route_m + home, jobs, self.drive_speed)


Phase = Literal["off", "going", "charging"]


@dataclass
class Recharger:
    settings: BatterySettings
    chargers: list[tuple[float, float]]
    driver: object  # a Driver that is also a drivers.base.Charger
    next_id: Callable[[], str]
    phase: Phase = "off"
    cmd_id: str = ""
    sent_at: float = 0.0
    retry_at: float = 0.0
    charges: int = 0  # completed charges
    guard: BatteryGuard | None = None  # the bidder's: a robot it starved goes to charge too
    home: tuple[float, float] | None = None  # where the robot starts: a charger there is tried first
    on_moved: Callable[[tuple[float, float]], None] = lambda at: None  # at a charger: the bidder prices from there
    # where the other live robots announce they are (Capabilities.position): a charger one of them
    # stands at is tried last
    taken: Callable[[], Sequence[tuple[float, float]]] = lambda: ()
    _todo: list[int] = field(default_factory=list)  # chargers still to try, in order

    @property
    def away(self) -> bool:
        return self.phase != "off"

    def maybe_start(self, now: float, state: DriverState | None) -> None:
        """The executor has nothing to do: go and charge if low."""
        if self.away or now < self.retry_at or state is None or not self.chargers:
            return
        starved = self.guard is not None and self.guard.starved and state.soc is not None \
            and state.soc < FULL_ENOUGH  # a job too big for a full battery is no reason to charge for ever
        if should_charge(self.settings, state.soc, idle=True) or starved:
            self._todo = charger_order(self.chargers, (state.x, state.y), self.home, self.taken())
            self._next(now)

    def _next(self, now: float) -> None:
        if not self._todo:  # every charger refused: back to work, look again later
            self.phase, self.retry_at = "off", now + RETRY_S
            return
        self.phase = "going"
        self.cmd_id = f"{self.next_id()}.charge.goto"
        self._send(now)

    def _send(self, now: float) -> None:
        self.sent_at = now
        if self.phase == "going":
            x, y = self.chargers[self._todo[0]]
            self.driver.goto(x, y, self.cmd_id, job_id="charge")  # type: ignore[attr-defined]
        elif self.phase == "charging":
            self.driver.charge(self.cmd_id, job_id="charge")  # type: ignore[attr-defined]

    def tick(self, now: float) -> None:
        if self.away and now - self.sent_at >= RESEND_S:
            self._send(now)  # no word yet: again, same id (the body runs an id once)

    def on_completion(self, done: Completion, now: float) -> bool:
        """Whether ``done`` was this role's (then it is handled here)."""
        if not self.away or done.cmd_id != self.cmd_id:
            return False
        if done.kind in ("cancelled", "rejected"):
            self._todo.pop(0)  # occupied (or unreachable): the next charger
            self._next(now)
        elif self.phase == "going":
            self.on_moved(self.chargers[self._todo[0]])
            self.phase, self.cmd_id = "charging", f"{self.next_id()}.charge"
            self._send(now)
        else:
            self.phase, self.charges, self._todo = "off", self.charges + 1, []
            if self.guard is not None:
                self.guard.starved = False
        return True
