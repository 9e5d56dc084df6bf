"""What a role asks the runtime to send: a small typed record, not a tuple of strings."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from tendernet.protocol.messages import Msg

Dest = Literal["inbox", "news", "reply"]
"""``inbox``: one robot's (``target`` = robot id); ``news``: every bidder of an order;
``reply``: the order's tenderer (``target`` = order id).  ``protocol.keys`` maps each to
its key expression."""


@dataclass(frozen=True, slots=True)
class Send:
    dest: Dest
    target: str
    msg: Msg
