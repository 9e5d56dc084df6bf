"""The driver a robot's agent executes with, as the fleet file chooses it.

``[driver] kind`` in the fleet file (a robot's own ``driver`` entry overrides the fleet's):

* ``"twin"``: :class:`~tendernet.agent.drivers.twin.TwinDriver`, the pymunk twin of the
  ``[twin]`` section, over the agent's own bus;
* ``"none"``: no driver: the robot plans (bids, holds contracts) but never executes;
* ``"auto"``: the twin when the fleet file has a ``[twin]`` endpoint, else none;
* ``"package.module:Class"``: a driver of your own (a real robot's).

**Constructor convention for your own driver** (the one thing ``make_driver`` assumes):
the class is called with keyword arguments only,

    Class(bus=bus, fleet=fleet, robot=robot, **options)

where ``bus`` is the agent's open :class:`~tendernet.protocol.bus.Bus` (use
``bus.subscribe(key, callback)`` and ``bus.put``, or ignore it and talk to your robot
your own way), ``fleet`` the :class:`~tendernet.protocol.fleet.FleetConfig`, ``robot``
this robot's id (its entry is ``fleet.robot(robot)``), and ``options`` the
driver's ``options`` table in the fleet file::

    [driver]
    kind = "mycompany.robots:Cr5Driver"
    options = { chassis_url = "http://10.0.0.5:1448", arm_ip = "10.0.0.6" }
  Take what you need and swallow the rest with ``**_``, as
:class:`~tendernet.agent.drivers.jsonline.JsonLineDriver` does.  The object must implement
:class:`~tendernet.agent.drivers.base.Driver`.  A class that cannot be imported, or
refuses those arguments, is a one-line :class:`~tendernet.protocol.fleet.FleetError`.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING

from tendernet.agent.drivers.base import Driver
from tendernet.protocol.fleet import DriverSettings, FleetConfig, FleetError

if TYPE_CHECKING:  # (a type only: importing the bus imports zenoh)
    from tendernet.protocol.bus import BusLike


def make_driver(settings: DriverSettings, bus: BusLike, fleet: FleetConfig, robot: str) -> Driver | None:
    """Build the driver ``settings`` names (see the module docstring); None for ``"none"``."""
    kind = settings.kind
    if kind == "auto":
        kind = "twin" if fleet.twin.listen is not None else "none"
    if kind == "none":
        return None
    if kind == "twin":
        # by name, like any driver of your own: drivers depend on the driver base only
        twin = importlib.import_module("tendernet.agent.drivers.twin")
        return twin.TwinDriver(bus, fleet.name, robot)
    module_name, _, class_name = kind.partition(":")
    if not module_name or not class_name:
        raise FleetError(f"driver {kind!r} of robot {robot}: expected 'twin', 'none' or 'package.module:Class'")
    try:
        module = importlib.import_module(module_name)
    except Exception as exc:  # ImportError, or the module failed while importing
        raise FleetError(f"driver {kind!r} of robot {robot}: cannot import {module_name} "
                         f"({type(exc).__name__}: {' '.join(str(exc).split())[:200]})") from None
    cls = getattr(module, class_name, None)
    if cls is None or not callable(cls):
        raise FleetError(f"driver {kind!r} of robot {robot}: {module_name} has no class {class_name}")
    try:
        driver = cls(bus=bus, fleet=fleet, robot=robot, **dict(settings.options))
    except TypeError as exc:
        why = " ".join(str(exc).split())[:200]
        raise FleetError(f"driver {kind!r} of robot {robot}: its constructor refused "
                         f"Class(bus=, fleet=, robot=, **options) ({why})") from None
    except Exception as exc:  # e.g. the robot's bridge refused the connection
        why = " ".join(str(exc).split())[:200] or type(exc).__name__
        raise FleetError(f"driver {kind!r} of robot {robot}: could not start ({type(exc).__name__}: {why})") from None
    if not isinstance(driver, Driver):
        raise FleetError(f"driver {kind!r} of robot {robot}: {class_name} does not implement the Driver protocol "
                         "(goto, pick, place, cancel, state, on_complete)")
    return driver
