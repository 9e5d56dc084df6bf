"""The fleet file: robots, their endpoints, Zenoh and timing settings (TOML or JSON).

```toml
name = "paper"              # fleet name: the key space is tn/<name>/...
metric = "euclidean"        # how bidders price travel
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
with their path, like instance files.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Literal

import msgspec
from tendernet.protocol.instance import InstanceError

Id = Annotated[str, msgspec.Meta(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.\-]+$")]
Endpoint = Annotated[str, msgspec.Meta(pattern=r"^(tcp|udp|tls|quic)/.+:\d+$")]


class RobotEntry(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    id: Id
    start: tuple[float, float]
    speed: Annotated[float, msgspec.Meta(gt=0, le=100)] = 1.0
    capabilities: dict[Id, Annotated[float, msgspec.Meta(ge=0)]] = {}
    listen: Endpoint
    speed_loaded: Annotated[float, msgspec.Meta(gt=0, le=100)] | None = None  # default 2/3 of speed (Table 7)
    radius: Annotated[float, msgspec.Meta(gt=0, le=10)] | None = None  # footprint; default: the layout's


class ZenohSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    lease_ms: Annotated[int, msgspec.Meta(ge=200, le=60_000)] = 2000
    connect: list[Endpoint] = []  # extra endpoints, e.g. a router or an order source
    config_file: str = ""  # a full Zenoh JSON5 config; the fields above override it


class TimingSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    bid_deadline_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 1.0
    confirm_deadline_s: Annotated[float, msgspec.Meta(gt=0, le=60)] = 0.5
    award_retries: Annotated[int, msgspec.Meta(ge=1, le=20)] = 3
    announce_s: Annotated[float, msgspec.Meta(gt=0, le=600)] = 2.0


class TwinSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    """The digital twin: where it listens, which layout, how fast its clock runs."""

    listen: Endpoint | None = None  # None: no twin; agents plan but do not execute
    layout: str = "open"
    speedup: Annotated[float, msgspec.Meta(gt=0, le=10_000)] = 10.0
    seed: int = 0
    price_by_layout: bool = True  # bidders price path lengths around the layout's obstacles


class CreditSettings(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    alpha: float = 0.3
    beta: Annotated[float, msgspec.Meta(gt=0)] = 10.0
    xi: Annotated[float, msgspec.Meta(ge=0)] = 2.0
    initial: Annotated[float, msgspec.Meta(ge=0)] = 5.0


class FleetConfig(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: Id
    robots: list[RobotEntry]
    metric: Literal["euclidean", "manhattan"] = "euclidean"
    zenoh: ZenohSettings = ZenohSettings()
    timing: TimingSettings = TimingSettings()
    credit: CreditSettings = CreditSettings()
    twin: TwinSettings = TwinSettings()

    def robot(self, robot_id: str) -> RobotEntry:
        for r in self.robots:
            if r.id == robot_id:
                return r
        raise InstanceError(f"robot {robot_id!r} is not in fleet {self.name!r} "
                            f"(robots: {', '.join(r.id for r in self.robots)})")


def load_fleet(path: str | Path) -> FleetConfig:
    """Read a fleet file; :class:`InstanceError` names the file and the path of a fault."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise InstanceError(f"{path}: cannot read ({exc.strerror})") from None
    try:
        if path.suffix == ".json":
            cfg = msgspec.json.decode(data, type=FleetConfig)
        else:
            cfg = msgspec.toml.decode(data, type=FleetConfig)
    except msgspec.DecodeError as exc:
        raise InstanceError(f"{path}: {exc}") from None
    seen: set[str] = set()
    for k, r in enumerate(cfg.robots):
        if r.id in seen:
            raise InstanceError(f"{path}: duplicate robot id {r.id!r} - at `$.robots[{k}].id`")
        seen.add(r.id)
    return cfg


def dump_fleet(cfg: FleetConfig, path: str | Path) -> Path:
    """Write a fleet file as JSON (what :func:`load_fleet` reads back for a ``.json`` path)."""
    path = Path(path)
    path.write_bytes(msgspec.json.format(msgspec.json.encode(cfg), indent=1))
    return path
