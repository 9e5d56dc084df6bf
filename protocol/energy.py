"""The battery model every process of a fleet shares: the twin accounts with it, bidders plan with it.

State of charge (``soc``) is a fraction of a full charge, 0..1.  The draw follows the
paper's Table 7: a composite robot operates **16.5 h without load and 9.5 h at full
load** (300 kg, the arm included), so driving with a load of ``L`` kg draws

    1/16.5 + (1/9.5 - 1/16.5) * min(L / 300, 1)      of a full charge per hour

(linear between the two figures the paper gives).  The paper says nothing about the arm
or about standing still; the defaults below are assumptions, written where a user can
change them (the fleet file's ``[battery]``): the arm working draws ``arm_factor`` times
the no-load draw, an idle robot ``idle_factor`` times it.  A charger adds
``charge_per_h`` of a full charge per hour.

Both sides use the same functions: the twin (sim2d) drains each body by what it did
(ground truth, like a real robot's battery management system), and a bidder checks
with :func:`job_energy` that a job leaves it above ``reserve`` before it bids.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from tendernet.protocol.types import MAX_SERVICE_S

Fraction = Annotated[float, msgspec.Meta(ge=0, le=1)]
Hours = Annotated[float, msgspec.Meta(gt=1e-4, le=1e4)]  # 0.36 s .. a year: a small battery for tests, too
Activity = Literal["drive", "arm", "idle", "charge"]


class BatterySettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The fleet file's ``[battery]``: present = robots have batteries the twin drains and bidders respect."""

    life_empty_h: Hours = 16.5  # hours of operation without load (Table 7)
    life_full_h: Hours = 9.5  # hours of operation at full load (Table 7)
    max_load_kg: Annotated[float, msgspec.Meta(gt=0, le=1e5)] = 300.0  # Table 7: maximum load, the arm included
    arm_factor: Annotated[float, msgspec.Meta(ge=0, le=100)] = 1.0  # arm working: x the no-load draw (assumed)
    idle_factor: Annotated[float, msgspec.Meta(ge=0, le=100)] = 0.2  # standing: x the no-load draw (assumed)
    charge_per_h: Annotated[float, msgspec.Meta(gt=0, le=1e4)] = 2.0  # at a charger: a full charge in 30 min
    initial: Fraction = 1.0  # state of charge when the fleet starts
    reserve: Fraction = 0.15  # no job is accepted that would end below this
    low: Fraction = 0.3  # below this, a robot with nothing to do goes to charge

    def __post_init__(self) -> None:
        if self.life_full_h > self.life_empty_h:
            raise ValueError("life_full_h must not exceed life_empty_h (a load cannot make the battery last longer)")
        if self.reserve > self.low:
            raise ValueError("reserve must not exceed low (a robot would refuse work before it went to charge)")


def drain_per_s(battery: BatterySettings, activity: Activity, load_kg: float = 0.0) -> float:
    """Fraction of a full charge used per second of ``activity``; negative while charging."""
    empty = 1.0 / (battery.life_empty_h * 3600.0)
    if activity == "drive":
        full = 1.0 / (battery.life_full_h * 3600.0)
        return empty + (full - empty) * min(max(load_kg, 0.0) / battery.max_load_kg, 1.0)
    if activity == "arm":
        return battery.arm_factor * empty
    if activity == "idle":
        return battery.idle_factor * empty
    return -battery.charge_per_h / 3600.0


def job_energy(battery: BatterySettings, drive_empty_s: float, drive_loaded_s: float, arm_s: float,
               load_kg: float = 0.0) -> float:
    """What one job costs, as a fraction of a full charge: driving to it empty, carrying, the arm's dwell."""
    drive_empty_s, drive_loaded_s, arm_s = (min(max(x, 0.0), 1000 * MAX_SERVICE_S)
                                            for x in (drive_empty_s, drive_loaded_s, arm_s))
    return (drive_empty_s * drain_per_s(battery, "drive", 0.0)
            + drive_loaded_s * drain_per_s(battery, "drive", load_kg)
            + arm_s * drain_per_s(battery, "arm"))


def can_afford(battery: BatterySettings, soc: float, energy: float) -> bool:
    """Whether a robot at ``soc`` can spend ``energy`` and stay at or above the reserve."""
    return soc - energy >= battery.reserve


def charge_time_s(battery: BatterySettings, soc: float, target: float = 1.0) -> float:
    """Seconds at a charger from ``soc`` to ``target``."""
    return max(target - soc, 0.0) / (battery.charge_per_h / 3600.0)
