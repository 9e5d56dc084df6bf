"""Who tenders an order: rendezvous (highest-random-weight) hashing over the live robots.

Every peer computes the same ranking from the same live set, so exactly one takes the
order; when it dies, the next in the ranking takes over.  During a membership change
two peers may briefly disagree; the bidders then only accept awards from the tenderer
their own view ranks first (see :class:`tendernet.agent.roles.bidder.Bidder`).
"""

from __future__ import annotations

import hashlib
from collections.abc import Iterable
from typing import NamedTuple


def _weight(order_id: str, robot: str) -> int:
    digest = hashlib.blake2b(f"{order_id}\x00{robot}".encode(), digest_size=8).digest()
    return int.from_bytes(digest, "big")


def ranking(order_id: str, live: Iterable[str]) -> list[str]:
    """Live robots in tendering order for ``order_id`` (first = the tenderer)."""
    return sorted(live, key=lambda r: (_weight(order_id, r), r), reverse=True)


def tenderer_of(order_id: str, live: Iterable[str]) -> str | None:
    ranked = ranking(order_id, live)
    return ranked[0] if ranked else None


class Claim(NamedTuple):
    """A robot's stated claim to tender an order: the epoch of its OrderState, and who stated it.

    The election above is each peer's *guess* from its own view of who is live; two peers
    with different views (a partition healing, a link that flaps) guess differently.  A
    claim is what a tenderer actually said, the same for every peer that heard it, so
    authority over an order follows claims and the election only fills in where no claim
    was heard yet (issue 8).
    """

    epoch: int
    tenderer: str


def outranks(order_id: str, stated: Claim, known: Claim | None) -> bool:
    """Whether ``stated`` wins over ``known``, the best claim heard so far (None: none yet).

    A higher epoch wins: its tenderer took the order over after the other was presumed
    lost.  At the same epoch the claim's own tenderer stating again is no contest, and two
    tenderers (both sides of a partition took it over, or both tendered it fresh) are
    ranked between themselves: never against a third robot some view elects, whom neither
    would step down for, and every peer that hears both picks the same one.
    """
    if known is None or stated.epoch > known.epoch:
        return True
    if stated.epoch < known.epoch:
        return False
    if stated.tenderer == known.tenderer:
        return True
    return tenderer_of(order_id, (stated.tenderer, known.tenderer)) == stated.tenderer
