"""What a robot lets in: every message is checked here before any role sees it.

In the order a message meets them, each cheaper than the next:

1. a message on a key where only live robots speak (to a robot, a tenderer's news) from a
   sender with no liveliness token is dropped before decoding (a string split);
2. a call for bids on an order nobody submitted, beyond its sender's rate, is dropped on
   its peeked (type, order id), before the pool is decoded;
3. decoding with validation (protocol/messages.py): an undecodable message is counted per
   key expression it arrived on (what a sender cannot forge) and logged with rate limits;
4. the sender a payload names must be the one its key names (the key is what the fleet's
   ACL authenticates);
5. replays and duplicates are dropped, per (sender, process), the fleet's principals in a
   table unknown names cannot evict; a number beyond this host's clock is refused
   (protocol/replay.py);
6. the authority rules (roles/authority.py): a well-formed message beyond its sender's
   authority is refused, counted per key and kind, and logged with rate limits.

The counts travel in the robot's contracts answer, which ``tendernet status`` shows.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

from tendernet.agent.roles.authority import Authority
from tendernet.agent.runtime.limits import TokenBuckets
from tendernet.agent.runtime.membership import Membership
from tendernet.agent.runtime.orderbook import OrderBook
from tendernet.protocol import keys
from tendernet.protocol.badlog import BadMessages
from tendernet.protocol.bus import BusEvent
from tendernet.protocol.messages import HeldContract, Msg, Order, WireError, decode, kind_of, peek_order
from tendernet.protocol.replay import ACCEPTED, ReplayWindow, process_of

log = logging.getLogger("tendernet.agent")

MAX_BAD_SENDERS = 256  # distinct claimed senders counted in Intake.bad; the rest under ("*", "*")
# Per-sender limits (runtime/limits.py).  New orders: a feeder submitting a shift's orders
# at once (issue 11: 200) fits the burst; a flood of invented ones is held to the rate.
ORDER_RATE, ORDER_BURST = 20.0, 500.0
# Calls for bids on an order this robot never received: legitimate only when the Order
# itself was lost (the feeder repeats it), so a few are priced and the rest dropped.
UNKNOWN_CFP_RATE, UNKNOWN_CFP_BURST = 1.0, 5.0
# Keys on which only a live robot speaks (to one robot, to a tenderer, a tenderer's news)
ROBOT_ONLY = frozenset({"to", "news"})


@dataclass
class Intake:
    members: Membership
    book: OrderBook
    authority: Authority
    clock: Callable[[], float]
    # undecodable or failing messages per (claimed sender, kind), bounded (the sender is
    # whatever a payload claims); logging and operators' counts use bad_in, keyed on the key
    bad: Counter[tuple[str, str]] = field(default_factory=Counter)
    bad_in: BadMessages = field(default_factory=lambda: BadMessages(log))
    # well-formed messages beyond their sender's authority, per (key expression, kind), rate-limited
    refusals: BadMessages = field(
        default_factory=lambda: BadMessages(log, what="refusing a message beyond its sender's authority"))
    # principals that are not robots (the fleet's [tls] clients): their replay windows are
    # kept like the robots' (members.fleet_ids), never evicted by unknown names
    clients: frozenset[str] = frozenset()
    replays: ReplayWindow = field(init=False)  # replays and duplicates of what others sent (__post_init__)
    order_limit: TokenBuckets = field(default_factory=lambda: TokenBuckets(ORDER_RATE, ORDER_BURST))
    unknown_cfp_limit: TokenBuckets = field(default_factory=lambda: TokenBuckets(UNKNOWN_CFP_RATE, UNKNOWN_CFP_BURST))
    _event_key: str = ""  # the key the message being handled arrived on

    def __post_init__(self) -> None:
        self.replays = ReplayWindow(known=self.members.fleet_ids | self.clients)

    def admit(self, event: BusEvent, now: float) -> Msg | None:
        """The message of a ``msg`` event, if it passes checks 1-5 (see the module's docstring)."""
        parts = event.key.split("/", 5)
        if len(parts) > 4 and parts[4] in ROBOT_ONLY and parts[3] not in self.members.live:
            self.refusals.record(event.key, "(not decoded)", parts[3], "from a robot that is not live", now)
            return None
        if len(parts) > 4 and parts[4] == "to" and not self._cfp_welcome(parts[3], event, now):
            return None
        msg = self.decode_keyed(event, now)
        if msg is None or not self._fresh(msg, event, now):
            return None  # undecodable, or a duplicate or a replay: already handled once (counted in replays)
        return msg

    def _fresh(self, msg: Msg, event: BusEvent, now: float) -> bool:
        """Check 5: False for a replay or a duplicate (counted in replays), or for a number
        beyond this host's clock (counted there and refused: it would have silenced its sender)."""
        verdict = self.replays.check(msg.sender, msg.seq, process_of(msg.msg_id))
        if verdict == "ahead":
            self.refusals.record(event.key, type(msg).__name__, msg.sender,
                                 "is numbered beyond this robot's clock and its skew allowance", now)
        return verdict in ACCEPTED

    def decode_keyed(self, event: BusEvent, now: float) -> Msg | None:
        """The message of ``event``, or None: undecodable (counted bad), or claiming another
        sender than its key names (refused)."""
        try:
            msg = decode(event.payload)
        except WireError as exc:
            kind, sender = kind_of(event.payload)
            self.count_sender(sender, kind)
            self.bad_in.record(event.key, kind, sender, exc, now)
            return None
        self._event_key = event.key
        if keys.sender_of(event.key) != msg.sender:
            self.refuse(msg, f"claims to be from {msg.sender[:64]} on a key of {keys.sender_of(event.key)}")
            return None
        return msg

    def authorized(self, msg: Msg, held: Iterable[HeldContract]) -> bool:
        """Check 6: False (and refused) if ``msg`` is beyond its sender's authority."""
        why = self.authority.refusal(msg, held)
        if why is not None:
            self.refuse(msg, why)
        return why is None

    def order_allowed(self, order: Order, now: float) -> bool:
        """A new order within its submitter's rate (else refused, and not remembered: the
        feeder repeats an order until it is taken, and every peer applies the same limit)."""
        if not self.book.room_for(order):
            self.refuse(order, "brings more work than its submitter (or all) may have in flight")
            return False
        if self.order_limit.allow(order.sender, now):
            return True
        self.refuse(order, "submits new orders faster than the limit")
        return False

    def count_sender(self, sender: str, kind: str) -> None:
        slot = (sender, kind) if (sender, kind) in self.bad or len(self.bad) < MAX_BAD_SENDERS else ("*", "*")
        self.bad[slot] += 1

    def refuse(self, msg: Msg, why: str) -> None:
        # keyed and rate-limited by the key it came on, never by the sender it claims (forgeable)
        self.refusals.record(self._event_key, type(msg).__name__, msg.sender, why, self.clock())

    def tick(self, now: float) -> None:
        self.bad_in.tick(now)
        self.refusals.tick(now)

    def _cfp_welcome(self, sender: str, event: BusEvent, now: float) -> bool:
        """False for a call for bids on an order nobody submitted, beyond ``sender``'s limit.

        Dropped without an answer (answering would double what a storm costs); a tenderer
        whose Order was really lost re-asks silent bidders, and the feeder repeats the Order.
        """
        kind, order_id = peek_order(event.payload)
        if kind != "cfp" or self.book.knows(order_id) or self.unknown_cfp_limit.allow(sender, now):
            return True
        self.refusals.record(event.key, "CallForBids", sender,
                             "calls for bids on orders nobody submitted, faster than the limit", now)
        return False
