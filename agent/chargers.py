"""The charger points of a layout, for agents (the same points the twin derives: protocol/chargers.py)."""

from __future__ import annotations

from functools import lru_cache

from tendernet.protocol.chargers import charger_points
from tendernet.sim2d.layout import load_layout


@lru_cache(maxsize=16)
def layout_chargers(layout: str) -> tuple[tuple[float, float], ...]:
    """Every charger point of ``layout`` (shipped name or file), zone by zone; () without a charging zone."""
    lay = load_layout(layout)
    return tuple(charger_points((z.min, z.max) for z in lay.zones if z.kind == "charging"))
