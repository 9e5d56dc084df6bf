"""Who may say what: one rule per wire message type, every robot applying them alike.

The table :data:`RULES` has a rule for every type of the wire union
(``protocol.messages.Wire``); a message whose type has no rule is refused (default deny),
and a unit test fails when a wire type is added without one.  A rule returns why its
message is beyond its sender's authority, or None.  In short:

* a robot speaks only for itself (announcements, bids, confirmations, progress, results),
  and only the robots of the fleet file are robots;
* calls for bids, cancels, order states and awarded notices come only from the order's
  rightful tenderer: the one this robot believes in (its election, then the best stated
  claim, roles/election.py ``outranks``); a cancel also from the tenderer that awarded the
  contract;
* credit updates only from a tenderer this robot has a contract with, within (7)'s bound;
* an Order from any principal (clients submit them; a restarted robot re-submits its own);
* awards reach the bidder, which declines them itself, so the tenderer hears why;
* a contracts answer comes only as the reply to a query, and the twin's drive messages only
  on the twin's keys: on an agent's keys both are refused.

The rules are pure over what the robot knows (:class:`OrderFacts`: its order book) and its
own contracts, so each is tested with a book and a list, no agent and no network.  Senders
are authenticated by their keys (a message's key names its sender; a secured fleet's ACL
binds keys to certificates); these rules bind to those identities.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass
from typing import Protocol

from tendernet.agent.roles.election import Claim, outranks, tenderer_of
from tendernet.protocol.messages import (
    Award,
    Awarded,
    Bid,
    CallForBids,
    Cancel,
    Capabilities,
    Clock,
    Confirm,
    Contracts,
    CreditUpdate,
    Decline,
    DriveCommand,
    DriveEvent,
    DriveState,
    HeldContract,
    Msg,
    NoBid,
    Order,
    OrderState,
    Progress,
    Result,
)


class TenderFacts(Protocol):
    @property
    def epoch(self) -> int: ...
    def may_report(self, robot: str, job_id: str) -> bool: ...


class OrderFacts(Protocol):
    """What the rules read of a robot's order book (runtime/orderbook.py ``OrderBook``)."""

    def believed(self, order_id: str) -> str | None: ...
    def claim(self, order_id: str) -> Claim | None: ...
    def knows(self, order_id: str) -> bool: ...
    def in_order(self, cfp: CallForBids) -> bool: ...
    def tender(self, order_id: str) -> TenderFacts | None: ...


@dataclass
class Authority:
    """The rules, over one robot's order book, live set and contracts."""

    me: str
    book: OrderFacts
    live: set[str]  # the membership's live set (the same object: it changes as robots come and go)
    contracts: Callable[[], Iterable[HeldContract]]  # this robot's held and completed contracts
    credit_beta: float  # the credit's upper limit beta (7)
    robots: frozenset[str] = frozenset()  # the fleet file's robots (empty: not checked, for tests of one rule)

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
        if self.book.tender(order_id) is not None:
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
        some peer electing a third robot that never tendered it (partition-tenderer seed 3001).
        Where no claim was heard yet, any stated one is better than a guess.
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
        awarded the contract).  A type with no rule in :data:`RULES` is refused.
        """
        rule = RULES.get(type(msg))
        if rule is None:
            return f"no rule admits a {type(msg).__name__} (default deny)"
        if self.robots and type(msg) in FROM_ROBOTS and msg.sender not in self.robots:
            return "is no robot of the fleet file"
        return rule(self, msg, held)


Rule = Callable[[Authority, Msg, Iterable[HeldContract]], "str | None"]


def _for_itself(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    # Bids, no-bids, confirmations, declines: a robot speaks only for itself
    assert isinstance(m, Bid | NoBid | Confirm | Decline)
    return "speaks for another robot" if m.sender != m.robot else None


def _announces(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    assert isinstance(m, Capabilities)
    return "announces for another robot" if m.sender != m.robot else None


def _reports(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    # Progress and results: for itself, and on a job the order's tender believes it may report on
    assert isinstance(m, Progress | Result)
    if m.sender != m.robot:
        return "speaks for another robot"
    tender = a.book.tender(m.order_id)
    if tender is not None and not tender.may_report(m.robot, m.job_id):
        return "reports on a job it does not hold"
    return None


def _calls(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    assert isinstance(m, CallForBids)
    if not (m.sender == m.tenderer == a.rightful(m.order_id)):
        return "calls for bids without being the order's tenderer"
    if a.book.knows(m.order_id) and not a.book.in_order(m):
        return "calls for bids on jobs that are not in the order"
    return None


def _states(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    assert isinstance(m, OrderState)
    return "states an order it does not tender" if m.sender != m.tenderer or not a.outranks(m) else None


def _cancels(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    assert isinstance(m, Cancel)
    if m.sender != a.rightful(m.order_id) and not any(
            h.tenderer == m.sender for h in held if h.order_id == m.order_id and h.job.job_id == m.job_id):
        return "cancels a contract it did not award"
    return None


def _announces_award(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    assert isinstance(m, Awarded)
    return "announces an award for an order it does not tender" if m.sender != a.rightful(m.order_id) else None


def _credits(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    assert isinstance(m, CreditUpdate)
    if m.robot == a.me and m.sender not in a.my_tenderers():
        return "updates credit without a contract with this robot"
    if m.credit > a.credit_beta:
        return "credit above its upper limit beta (7)"
    return None


def _admitted(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    # an Order from any principal; an Award reaches the bidder, which declines it itself
    return None


def _only_as_reply(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    return "a contracts answer comes only as the reply to a query"


def _twin_only(a: Authority, m: Msg, held: Iterable[HeldContract]) -> str | None:
    return "the twin's messages travel only on the twin's keys"


RULES: dict[type[Msg], Rule] = {
    Capabilities: _announces,
    Order: _admitted,
    CallForBids: _calls,
    Bid: _for_itself,
    NoBid: _for_itself,
    Award: _admitted,
    Confirm: _for_itself,
    Decline: _for_itself,
    Awarded: _announces_award,
    OrderState: _states,
    Cancel: _cancels,
    Progress: _reports,
    Result: _reports,
    CreditUpdate: _credits,
    Contracts: _only_as_reply,
    DriveCommand: _twin_only,
    DriveState: _twin_only,
    DriveEvent: _twin_only,
    Clock: _twin_only,
}
# Types only a robot of the fleet file sends (a client, the twin or an invented name may not)
FROM_ROBOTS: frozenset[type[Msg]] = frozenset({
    Capabilities, CallForBids, Bid, NoBid, Award, Confirm, Decline, Awarded, OrderState, Cancel, Progress,
    Result, CreditUpdate,
})
