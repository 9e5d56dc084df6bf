"""The goods of the warehouse: categories, their share of ordered items, and the SKUs (models).

Section 4.3: Omron industrial electrical components, six categories, 52 models, a
single product from 60 x 40 x 30 mm to 150 x 100 x 80 mm and 0.1-3.5 kg; the order mix
38 % relays, 27 % sensors, 15 % controllers, the rest switches and auxiliary parts; the
arm picks a piece in 5-8 s (section 1).  The paper names five categories in its mix
and three models (G3PE relays, E2E-X5ME1 proximity sensors, MY4N-GS relay modules); the
sixth category here is the relay modules it names apart from the relays, and it takes
its share out of the relays' 38 % (relays 26 % + relay modules 12 %).  The remaining 20 %
is split evenly between switches and auxiliary parts (the paper does not split it).

The shipped file is ``data/catalogue.json``; a user's own file has the same shape::

    {"name": "omron-components", "place_s_per_piece": 3.0,
     "categories": [{"id": "relays", "share": 0.26}, ...],
     "skus": [{"id": "G3PE-215B-DC12-24", "category": "relays", "size_mm": [100, 60, 40],
               "mass_kg": 0.28, "pick_s": 5.5}, ...]}

``share`` is the probability that an ordered item is of that category (they sum to 1);
``pick_s`` the arm's time per piece at the shelf; ``place_s_per_piece`` its time per
piece to place the goods at the picking area.  A malformed file raises
:class:`WarehouseError` naming the file and the JSON path, on one line.
"""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path
from typing import Annotated

import msgspec

from tendernet.protocol.errors import TendernetError
from tendernet.protocol.types import Id, explain

MAX_SKUS = 10_000
MAX_CATEGORIES = 64
SHARE_TOLERANCE = 1e-6

Millimetres = Annotated[float, msgspec.Meta(gt=0, le=10_000)]  # up to 10 m a side
Kilograms = Annotated[float, msgspec.Meta(gt=0, le=10_000)]
Seconds = Annotated[float, msgspec.Meta(ge=0, le=3600)]  # an arm motion of up to an hour per piece
Share = Annotated[float, msgspec.Meta(ge=0, le=1)]
Text = Annotated[str, msgspec.Meta(max_length=1000)]


class WarehouseError(TendernetError, ValueError):
    """A malformed catalogue, or storage that cannot be laid out; one line naming the file and path."""


class Category(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    id: Id
    share: Share  # probability that an ordered item is of this category
    description: Text = ""


class Sku(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    id: Id  # the model name, e.g. "E2E-X5ME1"
    category: Id
    size_mm: tuple[Millimetres, Millimetres, Millimetres]  # the packed product: length, width, height
    mass_kg: Kilograms
    pick_s: Seconds  # the arm's time per piece at the shelf
    description: Text = ""

    @property
    def volume_l(self) -> float:
        a, b, c = self.size_mm
        return a * b * c / 1e6


class Catalogue(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    name: Id
    categories: Annotated[list[Category], msgspec.Meta(min_length=1, max_length=MAX_CATEGORIES)]
    skus: Annotated[list[Sku], msgspec.Meta(min_length=1, max_length=MAX_SKUS)]
    place_s_per_piece: Seconds = 3.0  # the arm placing the goods at the picking area
    source: Text = ""

    def sku_map(self) -> dict[str, Sku]:
        """SKU id -> SKU (a fresh dict: build it once per use, not per look-up)."""
        return {s.id: s for s in self.skus}

    def of_category(self, category: str) -> list[Sku]:
        return [s for s in self.skus if s.category == category]


def check_catalogue(cat: Catalogue) -> Catalogue:
    """What a schema cannot say: unique ids, known categories, shares summing to 1, no empty category."""
    seen: set[str] = set()
    for k, c in enumerate(cat.categories):
        if c.id in seen:
            raise WarehouseError(f"duplicate category {c.id!r} - at `$.categories[{k}].id`")
        seen.add(c.id)
    total = math.fsum(c.share for c in cat.categories)
    if abs(total - 1.0) > SHARE_TOLERANCE:
        raise WarehouseError(f"category shares sum to {total:g}, not 1 - at `$.categories`")
    skus: set[str] = set()
    for k, s in enumerate(cat.skus):
        if s.id in skus:
            raise WarehouseError(f"duplicate SKU {s.id!r} - at `$.skus[{k}].id`")
        skus.add(s.id)
        if s.category not in seen:
            raise WarehouseError(f"unknown category {s.category!r} (categories: {', '.join(sorted(seen))}) "
                                 f"- at `$.skus[{k}].category`")
    used = {s.category for s in cat.skus}
    for k, c in enumerate(cat.categories):
        if c.share > 0 and c.id not in used:
            raise WarehouseError(f"category {c.id!r} has a share but no SKU - at `$.categories[{k}]`")
    return cat


def decode_catalogue(data: bytes, label: str = "catalogue") -> Catalogue:
    """Parse and check a catalogue; every failure is one :class:`WarehouseError` line naming ``label``."""
    try:
        cat = msgspec.json.decode(data, type=Catalogue)
    except msgspec.DecodeError as exc:  # ValidationError included: it names the JSON path
        raise WarehouseError(f"{label}: {explain(str(exc))}") from None
    except RecursionError:
        raise WarehouseError(f"{label}: nested too deeply to be a catalogue") from None
    try:
        return check_catalogue(cat)
    except WarehouseError as exc:
        raise WarehouseError(f"{label}: {exc}") from None


SHIPPED = "omron-components"


def load_catalogue(path: str | Path | None = None) -> Catalogue:
    """A catalogue file, or the shipped one (``None`` or ``"omron-components"``)."""
    if path is None or (str(path) == SHIPPED and not Path(path).exists()):
        data = resources.files("tendernet.agent.warehouse").joinpath("data/catalogue.json").read_bytes()
        return decode_catalogue(data, f"{SHIPPED} (shipped)")
    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise WarehouseError(f"{path}: cannot read ({exc.strerror})") from None
    return decode_catalogue(data, str(path))
