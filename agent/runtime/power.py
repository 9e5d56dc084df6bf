"""Wiring a robot's battery roles into its agent (fleet file ``[battery]``; roles/battery.py).

Only when the fleet has a ``[battery]`` and the driver reports a state of charge: the
bidder gets its reserve rule, the executor a :class:`~tendernet.agent.roles.battery.Recharger`
(when the driver can charge and the twin's layout has chargers).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

from tendernet.agent.chargers import layout_chargers
from tendernet.agent.drivers.base import Charger, Driver
from tendernet.agent.roles.battery import BatteryGuard, Recharger
from tendernet.agent.roles.bidder import Bidder
from tendernet.protocol.fleet import FleetConfig, RobotEntry


def attach_battery(fleet: FleetConfig, me: RobotEntry, bidder: Bidder, driver: Driver,
                   next_id: Callable[[], str],
                   taken: Callable[[], Sequence[tuple[float, float]]] = lambda: ()) -> Recharger | None:
    """The battery roles of one robot; ``taken``: where the other live robots announce they are."""
    if fleet.battery is None:
        return None
    chargers = list(layout_chargers(fleet.twin.layout)) if fleet.twin.layout else []
    recharger = Recharger(fleet.battery, chargers, driver, next_id, home=(float(me.start[0]), float(me.start[1])),
                          taken=taken) if chargers and isinstance(driver, Charger) else None

    def soc() -> float | None:
        st = driver.state()
        return None if st is None else st.soc

    bidder.battery = BatteryGuard(fleet.battery, soc, me.speed_loaded or me.speed * 2.0 / 3.0,
                                  away=lambda: recharger is not None and recharger.away, chargers=chargers)
    if recharger is not None:
        recharger.guard, recharger.on_moved = bidder.battery, bidder.moved_to
    return recharger


def soc_of(driver: Driver | None) -> float | None:
    """The state of charge the driver last reported (for Capabilities.soc), or None."""
    st = None if driver is None else driver.state()
    return None if st is None or st.soc is None else min(max(float(st.soc), 0.0), 1.0)
