"""Who tenders each order, as one robot decides it: election, take-over, stepping down.

An order that arrives is elected over the live set (rendezvous hashing, roles/election.py);
the robot elected asks every robot what it already holds of the order and tenders the
rest (a new order too: one re-submitted after a restart or a partition must not be
tendered twice).  When a tenderer leaves, the next robot in the ranking takes its orders
over the same way, with an epoch above every claim it heard, so that the states it sends
fence the former tenderer.  A state from a tenderer whose claim outranks this robot's
makes it believe that one, and step down if it tendered the order itself.

Held back: nothing is elected while the robot has never met a peer of its fleet file
(split brain, see runtime/membership.py), nor while its live set is rebuilt after a
reopen; both elect what they held back when they end (:meth:`Succession.elect_held_back`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

from tendernet.agent.roles.authority import Authority
from tendernet.agent.roles.election import Claim, tenderer_of
from tendernet.agent.runtime.membership import Membership
from tendernet.agent.runtime.orderbook import OrderBook, Tender
from tendernet.agent.runtime.queries import ContractQueries, Purpose
from tendernet.protocol.messages import Contracts, Order, OrderState

log = logging.getLogger("tendernet.agent")

# A restarted robot submits the orders it tendered again this often, at most this many times,
# until some tenderer states each (the fleet may take a few seconds to link up after a restart)
RESUBMIT_EVERY_S, RESUBMIT_TRIES = 1.0, 30
# (order, robot -> job held, epoch) -> its tender (roles/tenderer.py OrderTender.take_over)
TenderFactory = Callable[[Order, dict[str, str], int], Tender]


def holdings(order_id: str, lists: dict[str, Contracts]) -> tuple[dict[str, str], set[str]]:
    """From the robots' lists: who holds each job of ``order_id`` (the first robot by name
    when several do) and which are done."""
    held: dict[str, str] = {}
    done: set[str] = set()
    for robot, msg in sorted(lists.items()):
        for h in msg.contracts:
            if h.order_id == order_id:
                held.setdefault(h.job.job_id, robot)
                if h.done:
                    done.add(h.job.job_id)
    return held, done


@dataclass
class Succession:
    me: str
    book: OrderBook
    members: Membership
    authority: Authority
    queries: ContractQueries
    ask: Callable[[Purpose, str, float], None]  # start a contracts query (the agent sends it)
    new_tender: TenderFactory
    warm: Callable[[], None]  # the improvement worker may start now (its start-up overlaps the auction)

    def elect(self, order: Order, now: float) -> None:
        """Elect ``order``'s tenderer over the live set; if it is this robot, ask what is held of it first."""
        if self.members.resyncing:
            return  # elected over the rebuilt live set (see elect_held_back)
        tenderer = tenderer_of(order.order_id, self.members.live)
        self.book.believe(order.order_id, tenderer or "")
        if tenderer == self.me and not self.queries.asking("take_over", order.order_id):
            self.ask("take_over", order.order_id, now)

    def elect_held_back(self, now: float) -> None:
        """Orders held back while alone: elected now that a peer was met."""
        for order in self.book.unelected():
            self.elect(order, now)

    def maybe_take_over(self, order_id: str, now: float) -> None:
        """The believed tenderer of ``order_id`` left (or is not live after a rebuild): elect again."""
        if not self.book.knows(order_id) or self.members.resyncing:
            return  # (after a pause, the live set is rebuilt first: see reelect)
        new = tenderer_of(order_id, self.members.live)
        self.book.believe(order_id, new or "")
        if new != self.me or order_id in self.book.tenders or self.queries.asking("take_over", order_id):
            return
        self.book.record(order_id).succession = True
        self.ask("take_over", order_id, now)

    def robot_left(self, robot: str, now: float) -> None:
        for order_id in self.book.believing(robot):
            self.maybe_take_over(order_id, now)

    def reelect(self, now: float) -> None:
        """The live set was rebuilt: orders whose tenderer is not live (or is this robot) are elected again."""
        for order_id in self.book.order_ids():
            believed = self.book.believed(order_id)
            if order_id not in self.book.tenders and (believed not in self.members.live or believed == self.me):
                self.maybe_take_over(order_id, now)

    def take_over(self, order_id: str, lists: dict[str, Contracts], now: float) -> None:
        """The robots' lists are in: tender ``order_id`` from what they hold, if still elected."""
        order = self.book.order(order_id)
        if order is None or self.book.believed(order_id) != self.me or order_id in self.book.tenders \
                or self.members.resyncing:
            return  # membership changed again while the lists were on their way (or is being rebuilt)
        rec = self.book.record(order_id)
        elected = tenderer_of(order_id, self.members.live)
        if elected is not None and elected != self.me:
            # the robot whose loss started this came back meanwhile (a peer that resumed from a
            # freeze sees everyone leave and return within a moment): it tenders, not this one
            rec.believed, rec.succession = elected, False
            log.info("not taking over order %s: %s is live again", order_id, elected)
            return
        held, done = holdings(order_id, lists)
        how = "taking over" if rec.succession else "tendering"
        log.info("%s order %s (%d jobs, %d held by live robots, %d done)", how, order_id, len(order.jobs),
                 sum(1 for j in order.jobs if j.job_id in held), len(done))
        epoch = self.authority.take_over_epoch(order_id, rec.succession)
        rec.succession = False
        rec.claim = Claim(epoch, self.me)
        tender = self.new_tender(order, held, epoch)
        tender.completed.update(done & set(tender.assigned))  # a done job is neither re-tendered nor re-credited
        tender.changed_at = now  # say so at once: its state (and epoch) is what fences a former tenderer
        self.book.start_tender(order_id, tender)
        if not tender.improved:
            self.warm()

    def stated(self, state: OrderState, now: float) -> None:
        """A state this robot accepted (its sender outranks what it knew) about an order it knows."""
        order_id = state.order_id
        if state.sender != self.authority.rightful(order_id):
            self._succeeded_by(state)
        self.book.record(order_id).claim = Claim(state.epoch, state.sender)
        if state.done and state.sender == self.authority.rightful(order_id) and order_id not in self.book.tenders:
            self.book.finished(order_id, now)

    def _succeeded_by(self, state: OrderState) -> None:
        """Another robot tenders this order with a better claim: believe it; step down if this one tendered."""
        order_id = state.order_id
        previous = self.authority.rightful(order_id)
        self.book.believe(order_id, state.sender)
        if self.book.step_down(order_id):
            log.warning("order %s is tendered by %s (epoch %d) as well as by this robot: stepping down "
                        "(its audit reconciles what both allocated)", order_id, state.sender, state.epoch)
        else:
            log.info("order %s: now tendered by %s (epoch %d), not %s", order_id, state.sender, state.epoch,
                     previous or "(unknown)")


@dataclass
class Resubmission:
    """Orders journaled by this robot as their tenderer, submitted again after a restart.

    A restarted tenderer does not resume from its memory of the order (it may be stale: the
    fleet may have moved on without it); it submits the order as a feeder would, the present
    fleet elects a tenderer, and that tenderer starts from what the robots hold (as every
    tender does, :meth:`Succession.take_over`) and re-tenders the rest: jobs a robot lost
    with its journal included, which nobody else could know of after a restart of the whole
    fleet.  An order is submitted until some tenderer states it, or :data:`RESUBMIT_TRIES` times.
    """

    orders: dict[str, Order]
    submit: Callable[[Order], None]  # put the order on its key (the agent stamps and sends it)
    tries: int = 0
    next_at: float = 0.0

    def stated(self, order_id: str) -> None:
        self.orders.pop(order_id, None)

    def tick(self, now: float, tendered: dict[str, Tender]) -> None:
        if not self.orders or now < self.next_at:
            return
        self.next_at = now + RESUBMIT_EVERY_S
        self.tries += 1
        for order_id, order in list(self.orders.items()):
            if order_id in tendered or self.tries > RESUBMIT_TRIES:
                del self.orders[order_id]
                continue
            self.submit(order)
        if self.tries == 1 and self.orders:
            log.info("submitting again the %d orders this robot tendered before it restarted", len(self.orders))
