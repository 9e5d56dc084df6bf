"""Where the chargers are: points on a grid inside every charging zone of a layout.

A layout file names zones, not chargers; both the twin (which owns the physical fact that
a charger is free) and the agents (which drive to one) derive the same points from the
zones with :func:`charger_points`: in each ``charging`` zone, a grid of
``CHARGER_SPACING_M`` inset by half of it from the zone's edges (the ``paper-warehouse``
zone x 15-21, y 38-44 gives four chargers, at the four robots' start positions).
Pure geometry on rectangles, so the protocol layer can hold it.
"""

from __future__ import annotations

from collections.abc import Iterable

CHARGER_SPACING_M = 3.0
CHARGER_TOL_M = 0.6  # a robot this close to a charger point is at it


def charger_points(zones: Iterable[tuple[tuple[float, float], tuple[float, float]]],
                   spacing: float = CHARGER_SPACING_M) -> list[tuple[float, float]]:
    """Charger points of the charging zones ``(min, max)``, zone by zone, row by row (y, then x)."""
    out: list[tuple[float, float]] = []
    half = spacing / 2.0
    for (x0, y0), (x1, y1) in zones:
        nx, ny = max(int((x1 - x0) // spacing), 1), max(int((y1 - y0) // spacing), 1)
        xs = [x0 + half + i * spacing for i in range(nx)] if x1 - x0 >= spacing else [(x0 + x1) / 2]
        ys = [y0 + half + j * spacing for j in range(ny)] if y1 - y0 >= spacing else [(y0 + y1) / 2]
        out += [(round(x, 6), round(y, 6)) for y in ys for x in xs]
    return out
