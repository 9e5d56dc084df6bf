"""Per-sender rate limits: a flood from one sender cannot take a robot's time from real orders.

Token buckets keyed on the sender a message's key names (protocol/keys.py), bounded in
the number of senders tracked (the least recently seen is forgotten, so a flood of
invented names cannot grow memory; a forgotten sender starts again with a full bucket,
which a flood of new names cannot turn into more than ``burst`` each).  Time comes from
the caller, so the limits are testable with a fake clock.

Where the agent uses them (agent.py): new order ids per submitter, and calls for bids on
orders this robot has no Order for (a legitimate tenderer's calls follow an order every
robot received; calls for an order nobody submitted are what a rogue peer sends to make
the fleet price invented work).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field


@dataclass
class TokenBuckets:
    rate: float  # tokens per second per sender
    burst: float  # bucket size: what a sender may do at once
    max_senders: int = 1024
    limited: int = 0  # requests refused, in all
    _buckets: OrderedDict[str, tuple[float, float]] = field(default_factory=OrderedDict)  # sender -> (tokens, t)

    def allow(self, sender: str, now: float, cost: float = 1.0) -> bool:
        tokens, t = self._buckets.pop(sender, (self.burst, now))
        tokens = min(self.burst, tokens + max(0.0, now - t) * self.rate)
        ok = tokens >= cost
        if ok:
            tokens -= cost
        else:
            self.limited += 1
        self._buckets[sender] = (tokens, now)
        while len(self._buckets) > self.max_senders:
            self._buckets.popitem(last=False)
        return ok
