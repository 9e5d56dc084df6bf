"""Seeded customer orders (section 4.3): 5-15 goods an order, the paper's category mix, Poisson arrivals.

"uniformly distributed random order data (5-15 individual goods in a single order) ...
38 % relays, 27 % sensors, 15 % controllers, and the rest comprising switches and
auxiliary components": an order's number of pieces is uniform on 5..15; each piece's
category is drawn with the catalogue's ``share`` (relays and relay modules 26 % + 12 %,
see :mod:`.catalogue`), its model uniformly within the category; pieces of one model
become one order line with its quantity.  Orders arrive all at once (``arrival_s`` 0)
or as a Poisson process of ``rate_per_min`` orders a minute (exponential gaps).

Pure: the catalogue and a seeded ``np.random.Generator`` in, orders out.
"""

from __future__ import annotations

import numpy as np

from tendernet.agent.warehouse.catalogue import Catalogue
from tendernet.protocol.orders import MAX_ORDERS, Order, OrderLine

ITEMS = (5, 15)  # pieces per order, inclusive (section 4.3)


def order_ids(count: int, prefix: str = "o") -> list[str]:
    width = max(4, len(str(count)))
    return [f"{prefix}{k + 1:0{width}d}" for k in range(count)]


def arrivals(count: int, rng: np.random.Generator, rate_per_min: float | None = None) -> np.ndarray:
    """Arrival times (s): all 0, or a Poisson process of ``rate_per_min`` (exponential gaps of mean 60/rate)."""
    if rate_per_min is None:
        return np.zeros(count)
    if not rate_per_min > 0 or not np.isfinite(rate_per_min):
        raise ValueError(f"rate_per_min <= 0 not understood ({rate_per_min})")
    return np.cumsum(rng.exponential(60.0 / rate_per_min, count))


def generate_orders(catalogue: Catalogue, count: int, rng: np.random.Generator,
                    rate_per_min: float | None = None, items: tuple[int, int] = ITEMS,
                    prefix: str = "o") -> list[Order]:
    """``count`` orders drawn from ``catalogue``; see the module docstring."""
    lo, hi = items
    if not 1 <= lo <= hi:
        raise ValueError(f"items {items} not understood (need 1 <= low <= high)")
    if not 0 <= count <= MAX_ORDERS:
        raise ValueError(f"count {count} not understood (0 .. {MAX_ORDERS})")
    cats = [c for c in catalogue.categories if c.share > 0]
    share = np.array([c.share for c in cats])
    share = share / share.sum()
    members = [[s.id for s in catalogue.of_category(c.id)] for c in cats]
    times = arrivals(count, rng, rate_per_min)
    orders = []
    for oid, t in zip(order_ids(count, prefix), times, strict=True):
        n = int(rng.integers(lo, hi + 1))
        picks = rng.choice(len(cats), size=n, p=share)
        qty: dict[str, int] = {}  # first appearance keeps the line order
        for c in picks:
            sku = members[c][int(rng.integers(len(members[c])))]
            qty[sku] = qty.get(sku, 0) + 1
        orders.append(Order(id=oid, arrival_s=round(float(t), 3),
                            lines=[OrderLine(sku=s, qty=q) for s, q in qty.items()]))
    return orders
