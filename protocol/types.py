"""The value types every contract shares: the wire, the instance file and the fleet file.

An id is what can travel in a key expression and on the wire: letters, digits, ``_``,
``.``, ``-``, 1 to 128 characters.  Because the instance and fleet formats use the same
type, an id the wire could not carry is refused where the file is loaded, naming its
JSON path, instead of being rejected later by every agent.  Numbers are bounded so
that a hostile message cannot make a receiver compute with 1e300 or NaN.

The physical limits below (docs/instance-format.md, "Limits") are shared by the instance
file, the fleet file, the layout file and a job on the wire, so a value one of them
accepts every other can carry: a fleet file's robot can always announce itself, an
instance's task can always travel in an order.  Each is a msgspec constraint, so a value
beyond it fails while the file is parsed, naming its JSON path, and an upper bound also
refuses NaN and infinity.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

ID_PATTERN = r"^[A-Za-z0-9_.\-]+$"
ID_MAX = 128

def explain(message: str) -> str:
    """A msgspec error in words: the id rule instead of its regex (``"job 1"`` is not an id)."""
    return message.replace(f"Expected `str` matching regex {ID_PATTERN!r}",
                           "not an id (1-128 of letters, digits, '_', '.', '-'; no spaces or '/')")


Id = Annotated[str, msgspec.Meta(min_length=1, max_length=ID_MAX, pattern=ID_PATTERN)]
Finite = Annotated[float, msgspec.Meta(ge=-1e12, le=1e12)]
NonNegative = Annotated[float, msgspec.Meta(ge=0, le=1e12)]
Positive = Annotated[float, msgspec.Meta(gt=0, le=1e12)]
Count = Annotated[int, msgspec.Meta(ge=0, le=2**31)]
Coord = tuple[Finite, Finite]

# --- physical limits (one set for every file and for jobs on the wire) -------------------

MAX_COORD_M = 1e6  # |x|, |y| in metres: a 2000 km square; squared distances stay far from overflow
MIN_SPEED_M_S = 1e-3  # a robot slower than 1 mm/s is a typo, and 5e-324 made every time infinite
MAX_SPEED_M_S = 100.0  # the wire's bound on an announced speed
MAX_SERVICE_S = 86_400.0  # one day of dwell at one task
MAX_QUANTITY = 1e6  # a capability or requirement value
MAX_QUANTITIES = 64  # capabilities per robot, requirements per task (the wire's bound)
MAX_STOPS = 32  # further stops of one job (an order of 15 lines and its drop-off fits twice over)
MAX_PIECES = 10_000  # items the arm picks or places at one point

Coordinate = Annotated[float, msgspec.Meta(ge=-MAX_COORD_M, le=MAX_COORD_M)]
Point = tuple[Coordinate, Coordinate]
Speed = Annotated[float, msgspec.Meta(gt=MIN_SPEED_M_S, le=MAX_SPEED_M_S)]
ServiceTime = Annotated[float, msgspec.Meta(ge=0, le=MAX_SERVICE_S)]
Quantity = Annotated[float, msgspec.Meta(ge=0, le=MAX_QUANTITY)]
Quantities = Annotated[dict[Id, Quantity], msgspec.Meta(max_length=MAX_QUANTITIES)]

PORT = r"(?:[1-9][0-9]{0,3}|[1-5][0-9]{4}|6[0-4][0-9]{3}|65[0-4][0-9]{2}|655[0-2][0-9]|6553[0-5])"
HOST = r"(?:[A-Za-z0-9](?:[A-Za-z0-9\-]{0,61}[A-Za-z0-9])?(?:\.[A-Za-z0-9](?:[A-Za-z0-9\-]{0,61}[A-Za-z0-9])?)*" \
       r"|\[[0-9A-Fa-f:.]{2,45}\])"
ENDPOINT_PATTERN = rf"^(?:tcp|udp|tls|quic)/{HOST}:{PORT}$"
# A Zenoh locator: protocol/host:port, the host a name, a dotted IPv4 or a bracketed IPv6 address,
# the port 1..65535.  Anything else (``tcp/127.0.0.1:99999``, ``tcp/not an address:80``) fails
# where the fleet file is read, naming its path, instead of as a Zenoh error at start-up.
Endpoint = Annotated[str, msgspec.Meta(pattern=ENDPOINT_PATTERN, max_length=300)]



class Stop(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """One further point of a multi-stop job (a pick by order: its pick points, then the drop-off).

    A job visits its ``at`` (dwelling its ``service_s``), then each of its ``stops`` in
    the order given (dwelling each stop's ``service_s``), and ends at its last stop; a
    job without stops (a point task) ends where it starts.  The order of the stops is
    fixed by whoever built the job: planners sequence jobs, not the points inside one.

    What the arm does (``agent/roles/jobsteps.py``): at ``at`` and at every stop but the
    last it picks that point's ``pieces`` (a job's own ``pieces`` for ``at``; none if 0);
    the **last stop is a place of every piece the job picked**, its own ``pieces`` unused.
    This holds whatever the job's ``kind`` (which still names it for credit (7)).
    """

    at: Point
    service_s: ServiceTime = 0.0
    pieces: Annotated[int, msgspec.Meta(ge=0, le=MAX_PIECES)] = 0


Stops = Annotated[list[Stop], msgspec.Meta(max_length=MAX_STOPS)]

# What plans minimise (agent/planning/objective.py): the instance's and the fleet file's `objective`.
Objective = Literal["makespan", "distance"]
