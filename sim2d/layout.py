"""Warehouse layouts: a data file of rectangles (shelves, walls) and zones, users can edit.

```json
{"name": "paper-warehouse", "size": [54, 45], "robot_radius": 0.45,
 "obstacles": [{"id": "S01", "kind": "shelf", "min": [4, 6], "max": [12, 8], "category": "relays"}],
 "zones": [{"id": "pick", "kind": "picking", "min": [40, 2], "max": [52, 10]}]}
```
Coordinates in metres, world frame; ``origin`` is the floor's lower-left corner.  Obstacles are axis-aligned
rectangles (the paper's shelf units are); robots are discs of ``robot_radius``, so
planning inflates every obstacle by it.  A malformed file raises :class:`LayoutError`
naming the file and the JSON path.

Limits (docs/instance-format.md, "Limits"): at most :data:`MAX_OBSTACLES` obstacles and
:data:`MAX_ZONES` zones, a floor of at most 10 km a side, coordinates within the shared
+-1e6 m (``types.Coordinate``), a robot radius of at most 10 m.  The obstacle bound is
the roadmap's (``roadmap.py``).  Up to 64 obstacles (256 corners) it is the exact
visibility graph with its all-pairs table, O(corners^2 * boxes + corners^3) to build
(64 unit shelves: 0.26 s, 51 MiB traced); beyond, a sparse visibility graph searched on
demand, about linear to build.  Measured on a grid of unit shelves, this 2-core machine,
CPU seconds: 200 obstacles build in 0.26 s (3 MiB), 500 in 0.7 s (8 MiB), 2000 in 3.0 s
(31 MiB traced; the all-pairs table used to ask numpy for 954 GiB); pricing 200 new points
on the 2000-shelf site takes 24 s (90 MiB), cached afterwards.  All are msgspec
constraints, so the error names the JSON path while the file is parsed.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path
from typing import Annotated, Literal

import msgspec
import numpy as np

from tendernet.protocol.errors import TendernetError
from tendernet.protocol.types import Id, Point

MAX_OBSTACLES = 2048  # a site: the sparse roadmap of 2048 shelf units builds in about 3 s (see above)
MAX_ZONES = 256
MAX_SIDE_M = 10_000.0

Positive = Annotated[float, msgspec.Meta(gt=0, le=MAX_SIDE_M)]
Coord = Point  # bounded like every coordinate of every file: +-1e6 m, finite


class LayoutError(TendernetError, ValueError):
    """A malformed or inconsistent layout file; the message names the file and JSON path."""


class Rect(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    id: Id
    kind: Literal["shelf", "wall", "obstacle"] = "shelf"
    min: Coord
    max: Coord
    category: Annotated[str, msgspec.Meta(max_length=128)] = ""


class Zone(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    id: Id
    kind: Literal["picking", "parking", "charging", "storage", "other"]
    min: Coord
    max: Coord


class Layout(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: Id
    size: tuple[Positive, Positive]
    origin: Coord = (0.0, 0.0)  # world coordinates of the floor's lower-left corner
    robot_radius: Annotated[float, msgspec.Meta(ge=0, le=10)] = 0.45
    obstacles: Annotated[list[Rect], msgspec.Meta(max_length=MAX_OBSTACLES)] = []
    zones: Annotated[list[Zone], msgspec.Meta(max_length=MAX_ZONES)] = []

    def boxes(self, inflate: float | None = None) -> np.ndarray:
        """Obstacles as (k, 4) [x0, y0, x1, y1], grown by ``inflate`` (default: the robot radius)."""
        r = self.robot_radius if inflate is None else inflate
        if not self.obstacles:
            return np.zeros((0, 4))
        b = np.array([[*o.min, *o.max] for o in self.obstacles], dtype=np.float64)
        return b + np.array([-r, -r, r, r])

    def zone(self, kind: str) -> Zone:
        for z in self.zones:
            if z.kind == kind:
                return z
        raise LayoutError(f"layout {self.name!r} has no {kind!r} zone")


def check_layout(layout: Layout) -> Layout:
    w, h = layout.size
    ox, oy = layout.origin
    ids: set[str] = set()
    for k, o in enumerate(layout.obstacles):
        where = f"$.obstacles[{k}]"
        if o.id in ids:
            raise LayoutError(f"duplicate id {o.id!r} - at `{where}.id`")
        ids.add(o.id)
        if not all(np.isfinite([*o.min, *o.max])):
            raise LayoutError(f"coordinates must be finite - at `{where}`")
        if not (o.min[0] < o.max[0] and o.min[1] < o.max[1]):
            raise LayoutError(f"min must be below and left of max - at `{where}`")
        if o.min[0] < ox or o.min[1] < oy or o.max[0] > ox + w or o.max[1] > oy + h:
            raise LayoutError(f"rectangle leaves the {w} x {h} floor - at `{where}`")
    for k, z in enumerate(layout.zones):
        if not (z.min[0] < z.max[0] and z.min[1] < z.max[1]):
            raise LayoutError(f"min must be below and left of max - at `$.zones[{k}]`")
    return layout


def decode_layout(data: bytes, label: str = "layout") -> Layout:
    try:
        layout = msgspec.json.decode(data, type=Layout)
    except msgspec.DecodeError as exc:
        raise LayoutError(f"{label}: {exc}") from None
    except RecursionError:  # deep nesting (issue 9): one line, not a traceback
        raise LayoutError(f"{label}: nested too deeply to be a layout file") from None
    try:
        return check_layout(layout)
    except LayoutError as exc:
        raise LayoutError(f"{label}: {exc}") from None


def shipped_layouts() -> list[str]:
    return sorted(p.name[:-5] for p in resources.files("tendernet.sim2d.layouts").iterdir() if p.name.endswith(".json"))


def load_layout(name_or_path: str) -> Layout:
    """A layout file, or a shipped layout by name (``paper-warehouse``, ``paper-sec41``, ``open``)."""
    path = Path(name_or_path)
    if name_or_path in shipped_layouts() and not path.exists():
        data = resources.files("tendernet.sim2d.layouts").joinpath(f"{name_or_path}.json").read_bytes()
        return decode_layout(data, f"{name_or_path} (shipped)")
    try:
        data = path.read_bytes()
    except OSError as exc:
        known = ", ".join(shipped_layouts())
        raise LayoutError(f"{name_or_path}: cannot read ({exc.strerror}); shipped layouts: {known}") from None
    return decode_layout(data, str(path))
