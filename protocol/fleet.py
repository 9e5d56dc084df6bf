"""The fleet file: robots, their endpoints, Zenoh, timing, credit, twin and drivers (TOML or JSON).

It is a deployment contract read by every process of a fleet (agents, the twin, order
feeders, ``status``), just as the instance file is the planning contract, so it lives
in ``protocol/`` and imports nothing of the agent.

```toml
name = "paper"              # fleet name: the key space is tn/<name>/...
metric = "euclidean"        # how bidders price travel
objective = "makespan"      # or "distance": what bids, scoring and improvement minimise
[zenoh]
lease_ms = 2000             # the same on every node (ZENOH.md: the frozen node's lease counts)
[timing]
bid_deadline_s = 1.0
[[robots]]
id = "Robot1"
start = [1.0, 1.5]
speed = 0.5
capabilities = { move = 1 }
listen = "tcp/127.0.0.1:7501"
```
Every agent listens on its own endpoint and connects to every other robot's (peers do
not forward for other peers, so the fleet is a full mesh).  Unknown keys are rejected
with their path (:class:`FleetError`), like instance files.

Limits (docs/instance-format.md, "Limits"; deploy/README.md): robots' ``start``,
``speed`` and ``capabilities`` use the wire's bounded types (``types.Point``, ``Speed``,
``Quantities``), so whatever a fleet file accepts a robot can announce (NaN or infinity
used to load and then fail to decode at every peer); at most :data:`MAX_ROBOTS` robots;
endpoints are ``proto/host:port`` with a port in 1..65535 (``types.Endpoint``).

A secured fleet has a ``[tls]`` section (protocol/security.py, deploy/README.md):

```toml
[tls]
dir = "certs"               # ca.pem, <name>.pem, <name>.key; relative to this file
clients = ["ops"]           # principals that are not robots: order sources, status (`--as`)
```
Then every endpoint must be ``tls/HOST:PORT``, every process joins with its own
certificate (robots as their id, the twin as ``twin``, clients as one of ``clients``),
and the Zenoh ACL lets each certificate speak only under its own keys.  Client names
must differ from the robots' ids and from ``twin``.

The driver that moves each robot is chosen here too: ``driver = "twin"`` (the pymunk
twin of the ``[twin]`` section), ``"none"`` (plan but never execute), or
``"package.module:Class"`` for a real robot's driver, with its ``driver_options``
(a robot's own entry overrides the fleet's ``[driver]``).  The default, ``"auto"``,
is the twin when a ``[twin]`` endpoint is set, else none.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated, Literal

import msgspec

from tendernet.protocol import keys
from tendernet.protocol.energy import BatterySettings
from tendernet.protocol.errors import TendernetError
from tendernet.protocol.instance import MAX_ROBOTS, Credit
from tendernet.protocol.types import ENDPOINT_PATTERN, Endpoint, Id, Objective, Point, Quantities, Speed, explain


class FleetCredit(Credit, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The instance's ``credit`` section, strict: in a fleet file a typo is an error, not a default."""


class FleetError(TendernetError, ValueError):
    """A fleet file that cannot be read or does not make sense; the message names the path."""


DriverName = Annotated[str, msgspec.Meta(pattern=r"^(auto|none|twin|[A-Za-z_][\w.]*:[A-Za-z_]\w*)$")]
DriverOption = str | float | int | bool | list[str | float | int]


class DriverSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """Which driver moves a robot, and what it is built with (see the module docstring)."""

    kind: DriverName = "auto"
    options: dict[str, DriverOption] = {}


class RobotEntry(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    id: Id
    start: Point
    speed: Speed = 1.0
    capabilities: Quantities = {}
    listen: Endpoint
    speed_loaded: Speed | None = None  # default 2/3 of speed (Table 7)
    radius: Annotated[float, msgspec.Meta(gt=0, le=10)] | None = None  # footprint; default: the layout's
    driver: DriverSettings | None = None  # None: the fleet's [driver]


class ZenohSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    lease_ms: Annotated[int, msgspec.Meta(ge=200, le=60_000)] = 2000
    # extra endpoints, e.g. a router or an order source
    connect: Annotated[list[Endpoint], msgspec.Meta(max_length=MAX_ROBOTS)] = []
    config_file: str = ""  # a full Zenoh JSON5 config; the fields above override it


class TimingSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The fleet's timing, one table: the fleet file's ``[timing]``, which the agents hand to
    their tenderers (roles/tenderer.py) as it is; every field can be set in the file.

    ``bid_deadline_s``: a round closes when every eligible bidder answered or after this
    (bidders stop pricing at half of it); ``confirm_deadline_s``: an award not confirmed
    within this is sent again, ``award_retries`` times in all, then given up (struck and
    cancelled, the job stays pooled); ``strikes``: declines or silences after which a robot
    is not awarded that job again; ``retry_idle_s``: the wait before a new round when nobody
    eligible is live; ``parallel_transfers``: transfers of the improvement step in flight at
    once, each between two robots no other one in flight involves (one at a time cost ~30 ms
    each on the 2-core machine: 2 s for 70); ``announce_s``: how often a robot repeats its
    capabilities and position; ``awards_per_round``: bids one round of the auction may
    award, distinct jobs to distinct robots in score order (17) with the fleet makespan
    (16) updated after each; 1 is the paper's protocol, one award per round (10: measured
    at 10 agents x 200 tasks, 27 rounds instead of 200, the settled plan as good);
    ``pricing_budget_s``: the wall time a bidder's GA may spend re-ordering its list for
    one call for bids (tasks it did not reach keep their cheapest-insertion price, an
    upper bound); None = half the bid deadline; 0 (the default) = cheapest-insertion
    prices (14) only, the list tidied (2-opt, or-opt) once the auction is quiet.  Why 0:
    a round lasts as long as its slowest winner's re-pricing, ten GAs share the 2-core
    machine, and the improvement step after the auction re-plans every list anyway
    (measured at 10 agents x 200 tasks, one run: settle 5.0 s and makespan 30.90 with
    insertion prices, 11.1 s and 31.58 with the GA's; docs/performance.md).

    The bounds are checked on decoding (the ``Meta``) and on construction in code
    (``__post_init__``), so a tenderer built in a test is held to the same rules.
    """

    bid_deadline_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 1.0
    confirm_deadline_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 0.5
    award_retries: Annotated[int, msgspec.Meta(ge=1, le=20)] = 3
    strikes: Annotated[int, msgspec.Meta(ge=1, le=20)] = 2
    retry_idle_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 0.5
    parallel_transfers: Annotated[int, msgspec.Meta(ge=1, le=MAX_ROBOTS)] = 4
    announce_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 2.0
    awards_per_round: Annotated[int, msgspec.Meta(ge=1, le=MAX_ROBOTS)] = 10
    pricing_budget_s: Annotated[float, msgspec.Meta(ge=0, le=60)] | None = 0.0

    def __post_init__(self) -> None:
        for name in ("bid_deadline_s", "confirm_deadline_s", "retry_idle_s", "announce_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"{name} <= 0 not understood ({getattr(self, name)}).")
        for name in ("award_retries", "strikes", "parallel_transfers", "awards_per_round"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} < 1 not understood ({getattr(self, name)}).")


class TwinSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The digital twin: where it listens, which layout, how fast its clock runs."""

    listen: Endpoint | None = None  # None: no twin; agents plan but do not execute
    layout: str = "open"
    speedup: Annotated[float, msgspec.Meta(gt=0, le=10_000)] = 10.0
    seed: int = 0
    price_by_layout: bool = True  # bidders price path lengths around the layout's obstacles


TWIN_PRINCIPAL = keys.TWIN  # the twin's name in a secured fleet: its certificate is <dir>/twin.pem


class TlsSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """A secured fleet (protocol/security.py): mutual TLS, and an ACL binding each certificate to its keys."""

    dir: str = "certs"  # ca.pem and <principal>.pem / .key; relative to the fleet file
    # principals that are not robots (order sources, status); the first is the default of --as
    clients: Annotated[list[Id], msgspec.Meta(max_length=MAX_ROBOTS)] = []


class FleetConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: Id
    robots: Annotated[list[RobotEntry], msgspec.Meta(max_length=MAX_ROBOTS)]
    metric: Literal["euclidean", "manhattan"] = "euclidean"
    zenoh: ZenohSettings = ZenohSettings()
    timing: TimingSettings = TimingSettings()
    credit: FleetCredit = FleetCredit()
    twin: TwinSettings = TwinSettings()
    driver: DriverSettings = DriverSettings()
    tls: TlsSettings | None = None  # None: plain links, no access control (a lab)
    # what the tenderers' scoring (16)-(17), the bidders' prices and the improvement step
    # minimise: the latest completion time (ties: total distance) or the total distance
    objective: Objective = "makespan"
    # robots with batteries (protocol/energy.py): the twin drains them, bidders keep a
    # reserve, a robot low on charge goes to a charger; None: no battery accounting
    battery: BatterySettings | None = None

    def driver_of(self, robot_id: str) -> DriverSettings:
        """The robot's driver settings, ``auto`` resolved: the twin if there is one, else none."""
        chosen = self.robot(robot_id).driver or self.driver
        if chosen.kind == "auto":
            return DriverSettings(kind="twin" if self.twin.listen is not None else "none", options=chosen.options)
        return chosen

    def robot(self, robot_id: str) -> RobotEntry:
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise FleetError(f"robot {robot_id!r} is not in fleet {self.name!r} "
                            f"(robots: {', '.join(r.id for r in self.robots)})")


_UNKNOWN = re.compile(r"^Object contains unknown field `([^`]+)`(?: - at `([^`]+)`)?$")
_NOT_ENDPOINT = f"Expected `str` matching regex {ENDPOINT_PATTERN!r}"


def _key_path(message: str) -> str:
    """msgspec names the object holding an unknown key; name the key itself (``$.robots[0].speeed``).

    An endpoint that fails its pattern is said in words, not as the 300-character regex.
    """
    if message.startswith(_NOT_ENDPOINT):
        return ("not an endpoint proto/host:port (tcp, udp, tls or quic; a host name, an IPv4 or [IPv6] "
                "address; a port in 1..65535)" + message[len(_NOT_ENDPOINT):])
    m = _UNKNOWN.match(message)
    if m is None:
        return message
    return f"unknown key `{m.group(1)}` - at `{m.group(2) or '$'}.{m.group(1)}`"


def load_fleet(path: str | Path) -> FleetConfig:
    """Read a fleet file; :class:`FleetError` names the file and the path of a fault."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise FleetError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        if path.suffix == ".json":
            cfg = msgspec.json.decode(data, type=FleetConfig)
        else:
            cfg = msgspec.toml.decode(data, type=FleetConfig)
    except msgspec.DecodeError as exc:
        raise FleetError(f"{path}: {explain(_key_path(str(exc)))}") from None
    except RecursionError:
        raise FleetError(f"{path}: nested too deeply to be a fleet file") from None
    if cfg.zenoh.config_file and not Path(cfg.zenoh.config_file).is_absolute():
        # relative to the fleet file, like any path in it, not to wherever the command runs
        zenoh = msgspec.structs.replace(cfg.zenoh, config_file=str((path.parent / cfg.zenoh.config_file).resolve()))
        cfg = msgspec.structs.replace(cfg, zenoh=zenoh)
    if cfg.tls is not None:
        cfg = _check_tls(path, cfg)
    seen: set[str] = set()
    for k, r in enumerate(cfg.robots):
        if r.id in seen:
            raise FleetError(f"{path}: duplicate robot id {r.id!r} - at `$.robots[{k}].id`")
        seen.add(r.id)
        if cfg.driver_of(r.id).kind == "twin" and cfg.twin.listen is None:
            where = f"$.robots[{k}].driver.kind" if r.driver is not None else "$.driver.kind"
            raise FleetError(f"{path}: driver 'twin' needs a [twin] listen endpoint - at `{where}`")
    return cfg


def _check_tls(path: Path, cfg: FleetConfig) -> FleetConfig:
    """A secured fleet: TLS endpoints only, principals' names distinct; the directory made absolute."""
    assert cfg.tls is not None
    ends = [(f"$.robots[{k}].listen", r.listen) for k, r in enumerate(cfg.robots)]
    ends += [(f"$.zenoh.connect[{k}]", e) for k, e in enumerate(cfg.zenoh.connect)]
    if cfg.twin.listen is not None:
        ends.append(("$.twin.listen", cfg.twin.listen))
    for where, endpoint in ends:
        if not endpoint.startswith("tls/"):
            raise FleetError(f"{path}: with [tls], every endpoint is tls/HOST:PORT, not {endpoint!r} - at `{where}`")
    robots = {r.id for r in cfg.robots}
    for k, c in enumerate(cfg.tls.clients):
        if c in robots or c == TWIN_PRINCIPAL or c in cfg.tls.clients[:k]:
            what = "a robot's id" if c in robots else "the twin's name" if c == TWIN_PRINCIPAL else "listed twice"
            raise FleetError(f"{path}: client {c!r} is {what}; a certificate's name is one principal - "
                             f"at `$.tls.clients[{k}]`")
    if cfg.twin.listen is not None and TWIN_PRINCIPAL in robots:
        raise FleetError(f"{path}: robot id {TWIN_PRINCIPAL!r} is the twin's certificate name in a secured fleet")
    if not Path(cfg.tls.dir).is_absolute():  # relative to the fleet file, like config_file
        tls = msgspec.structs.replace(cfg.tls, dir=str((path.parent / cfg.tls.dir).resolve()))
        cfg = msgspec.structs.replace(cfg, tls=tls)
    return cfg


def dump_fleet(cfg: FleetConfig, path: str | Path) -> Path:
    """Write a fleet file as JSON (what :func:`load_fleet` reads back for a ``.json`` path)."""
    path = Path(path)
    path.write_bytes(msgspec.json.format(msgspec.json.encode(cfg), indent=1))
    return path
