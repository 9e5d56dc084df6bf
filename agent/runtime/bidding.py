"""The bidder side of a robot's loop: calls for bids priced, awards confirmed, states obeyed.

The robot's :class:`~tendernet.agent.roles.bidder.Bidder` is a pure state machine; this
desk hands it what the intake let in (runtime/intake.py) and sends its answers to the
order's tenderer.  It adds what only the loop knows: a call that names its jobs is
resolved against the order this robot holds (else it asks for the pool in full); a robot
that is recovering its journal takes no new work; a confirmed award's sequence number
fences older order states (runtime/orderbook.py); the award is followed by pricing the
next round's pool at once, while the confirmation travels.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from tendernet.agent.roles.authority import Authority
from tendernet.agent.roles.bidder import Bidder
from tendernet.agent.roles.send import Send
from tendernet.agent.runtime.orderbook import OrderBook
from tendernet.protocol.messages import Award, Awarded, CallForBids, Cancel, Confirm, CreditUpdate, NoBid, OrderState

ToBidder = CallForBids | Award | Cancel | OrderState | Awarded | CreditUpdate


@dataclass
class BidDesk:
    me: str
    bidder: Bidder
    book: OrderBook
    authority: Authority
    send: Callable[[list[Send]], None]
    next_id: Callable[[], str]

    def on_message(self, msg: ToBidder, now: float, recovering: bool, batch_at: float) -> None:
        """``batch_at``: when the loop's batch of events began (pricing counts its budget from there)."""
        if isinstance(msg, CallForBids) and msg.pool_ids:
            resolved = self.book.resolved(msg)
            if resolved is None:  # named jobs of an order it does not hold: ask for them in full
                self.no_bid(msg, "the call named jobs of an order it does not hold", needs_jobs=True)
                return
            msg = resolved
        match msg:
            case CallForBids() if recovering:
                self.no_bid(msg, "recovering: its journal was lost, reconciling first")
            case Award() if recovering and not self.bidder.holds(msg.order_id, msg.job.job_id):
                self.send([Send("reply", msg.order_id, self.bidder._decline(msg, "recovering its journal"))])
            case CallForBids():  # from the rightful tenderer (checked in the intake, rate-limited there)
                # priced within what is left of its budget since this batch began (it may have
                # waited behind other work of the loop)
                self.send([Send("reply", msg.order_id, self.bidder.on_cfp(msg, batch_at))])
            case Award():
                rightful = msg.sender == self.authority.rightful(msg.order_id)
                reply = self.bidder.on_award(msg, tenderer_ok=rightful, now=now)
                self.send([Send("reply", msg.order_id, reply)])
                if isinstance(reply, Confirm):
                    self.book.confirmed(msg.order_id, msg.job.job_id, msg.sender, msg.seq)
                    # the next call for bids will most likely be this pool less this job: price it
                    # now, while the confirmation travels and the tenderer opens the round
                    self.bidder.prefetch(msg.order_id)
            case Cancel() if msg.robot == self.me:
                self.bidder.on_cancel(msg)
            case OrderState():
                held = {(h.order_id, h.job.job_id) for h in self.bidder.held}
                self.bidder.on_state(self.book.fenced(msg, self.me, held))
            case Awarded():
                self.bidder.on_awarded(msg)
            case CreditUpdate() if msg.robot == self.me:
                self.bidder.credit[msg.kind] = msg.credit

    def no_bid(self, cfp: CallForBids, reason: str, needs_jobs: bool = False) -> None:
        self.send([Send("reply", cfp.order_id, NoBid(sender=self.me, msg_id=self.next_id(), order_id=cfp.order_id,
                                                     round=cfp.round, robot=self.me, needs_jobs=needs_jobs,
                                                     reason=reason))])
