"""Who may say what about an order: the receiver-side rules every robot applies alike.

A robot speaks only for itself (announcements, bids, confirmations, progress, results);
calls for bids, cancels, order states and awarded notices come only from the order's
rightful tenderer; credit updates only from a tenderer this robot has a contract with,
and within the credit's bounds (formula 7).  Awards are not refused here: the bidder
declines them itself, so the tenderer hears why.

The tables these rules read are the order book's (runtime/orderbook.py): per order, the
tenderer this robot believes in and the best claim (epoch, tenderer) it heard.  The
rules are pure over them: :class:`Authority` reads, never changes, the book, so each rule
is tested with a book and a list of contracts, no agent and no network.

Issue 9 made senders authenticated (a message's key names its sender and the fleet's
ACL binds keys to certificates); these checks bind to those identities unchanged.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

from tendernet.agent.roles.election import Claim, outranks, tenderer_of
from tendernet.agent.runtime.orderbook import OrderBook
from tendernet.protocol.messages import (
    Awarded,
    Bid,
    CallForBids,
    Cancel,
    Capabilities,
    Confirm,
    CreditUpdate,
    Decline,
    HeldContract,
    Msg,
    NoBid,
    OrderState,
    Progress,
    Result,
)


@dataclass
class Authority:
    """The rules, over one robot's order book, live set and contracts."""

    me: str
    book: OrderBook
    live: set[str]  # the membership's live set (the same object: it changes as robots come and go)
    contracts: Callable[[], Iterable[HeldContract]]  # this robot's held and completed contracts
    credit_beta: float  # the credit's upper limit beta (7)

    def rightful(self, order_id: str) -> str:
        """The tenderer this robot believes in for ``order_id``.

        The one it recorded when the order arrived (updated on take-over); for an order it
        has not seen, the election over its live set *without itself*: a robot that does
        not tender an order cannot be its tenderer, and a robot restarted from its journal
        (which forgot its claims) must believe the peer that took its order over.
        """
        believed = self.book.believed(order_id)
        if believed is not None:
            return believed
        if order_id in self.book.tenders:
            return self.me
        return tenderer_of(order_id, self.live - {self.me}) or ""

    def known_claim(self, order_id: str) -> Claim | None:
        """The claim a new state must beat: this robot's own tender's, else the best heard."""
        own = self.book.tender(order_id)
        return Claim(own.epoch, self.me) if own is not None else self.book.claim(order_id)

    def outranks(self, state: OrderState) -> bool:
        """Whether ``state``'s sender may state the order: its claim (epoch, sender) wins over
        the best claim this robot heard, or over its own tender (roles/election.py ``outranks``).

        The rule every peer applies alike, to what tenderers said rather than to whom its own
        view elects: two tenderers of one order (a frozen one that came back, both sides of a
        healed partition) end with one, the same for all, even when a link that flapped left
        some peer electing a third robot that never tendered it (issue 8, partition-tenderer
        seed 3001).  Where no claim was heard yet, any stated one is better than a guess.
        """
        return outranks(state.order_id, Claim(state.epoch, state.sender), self.known_claim(state.order_id))

    def take_over_epoch(self, order_id: str, succession: bool) -> int:
        """The epoch this robot claims when it starts tendering ``order_id``: above every
        tenderer of it this robot heard of; a succession is above its predecessor even if
        none of the predecessor's states arrived here (epoch 1 at least)."""
        known = self.book.claim(order_id)
        return (known.epoch if known is not None else 0 if succession else -1) + 1

    def my_tenderers(self) -> set[str]:
        """Who may update this robot's credit: whoever awarded one of its contracts, and the
        present tenderer of each of their orders (a take-over does not rewrite the contract)."""
        contracts = list(self.contracts())
        return {h.tenderer for h in contracts} | {self.rightful(o) for o in {h.order_id for h in contracts}}

    def reply_to(self, order_id: str) -> str:
        """Who answers, confirmations and results about ``order_id`` go to: its tenderer as this
        robot believes (the one whose call or award it answered), else the one that awarded its contract."""
        return self.rightful(order_id) or next(
            (h.tenderer for h in self.contracts() if h.order_id == order_id), "")

    def refusal(self, msg: Msg, held: Iterable[HeldContract]) -> str | None:
        """Why ``msg`` is beyond its sender's authority (None: it may say this).

        ``held``: this robot's open contracts (a cancel is accepted from the tenderer that
        awarded the contract).  Bids are not bounded below: (14)'s extra-cost term is
        negative when the GA re-orders the list better than it stood.
        """
        match msg:
            case Capabilities() if msg.sender != msg.robot:
                return "announces for another robot"
            case Bid() | NoBid() | Confirm() | Decline() | Progress() | Result() if msg.sender != msg.robot:
                return "speaks for another robot"
            case CallForBids() if not (msg.sender == msg.tenderer == self.rightful(msg.order_id)):
                return "calls for bids without being the order's tenderer"
            case CallForBids() if self.book.knows(msg.order_id) and not self.book.in_order(msg):
                return "calls for bids on jobs that are not in the order"
            case OrderState() if msg.sender != msg.tenderer or not self.outranks(msg):
                return "states an order it does not tender"
            case Cancel() if msg.sender != self.rightful(msg.order_id) and not any(
                    h.tenderer == msg.sender for h in held
                    if h.order_id == msg.order_id and h.job.job_id == msg.job_id):
                return "cancels a contract it did not award"
            case Awarded() if msg.sender != self.rightful(msg.order_id):
                return "announces an award for an order it does not tender"
            case Result() | Progress() if (t := self.book.tender(msg.order_id)) is not None and \
                    not t.may_report(msg.robot, msg.job_id):
                return "reports on a job it does not hold"
            case CreditUpdate() if msg.robot == self.me and msg.sender not in self.my_tenderers():
                return "updates credit without a contract with this robot"
            case CreditUpdate() if msg.credit > self.credit_beta:
                return "credit above its upper limit beta (7)"
        return None
