"""Who tenders an order: rendezvous (highest-random-weight) hashing over the live robots.

Every peer computes the same ranking from the same live set, so exactly one takes the
order; when it dies, the next in the ranking takes over.  During a membership change
two peers may briefly disagree; the bidders then only accept awards from the tenderer
their own view ranks first (see :class:`tendernet.agent.roles.bidder.Bidder`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable


def _weight(order_id: str, robot: str) -> int:
    digest = hashlib.blake2b(f"{order_id}\x00{robot}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big")


def ranking(order_id: str, live: Iterable[str]) -> list[str]:
    """Live robots in tendering order for ``order_id`` (first = the tenderer)."""
    return sorted(live, key=lambda r: (_weight(order_id, r), r), reverse=True)


def tenderer_of(order_id: str, live: Iterable[str]) -> str | None:
    ranked = ranking(order_id, live)
    return ranked[0] if ranked else None
