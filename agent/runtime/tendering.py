"""The tenderer side of a robot's loop: its tenders ticked, audited, improved, answered.

Each order this robot tenders is an ``OrderTender`` (roles/tenderer.py), a pure state
machine; this desk drives all of them from the agent's loop: their timers (rounds,
deadlines, the state repeated every :data:`STATE_EVERY_S` and at once when the plan
settles), the audit that checks them against what the robots hold (reconcile), the
improvement step once an order is allocated (runtime/improvement.py), and the bidders'
answers and reports.  What they send goes out through the agent (``send``).
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from tendernet.agent.roles.send import Send
from tendernet.agent.runtime.improvement import ImprovementStep
from tendernet.agent.runtime.improver import Routes
from tendernet.agent.runtime.membership import Membership
from tendernet.agent.runtime.orderbook import OrderBook, Tender
from tendernet.agent.runtime.queries import ContractQueries, Purpose
from tendernet.protocol.messages import Bid, Capabilities, Confirm, Contracts, Decline, NoBid, Progress, Result

log = logging.getLogger("tendernet.agent")

STATE_EVERY_S = 1.0  # how often a tenderer repeats its orders' state (it heals lost cancels and news)
ToTender = Bid | NoBid | Confirm | Decline | Result | Progress


@dataclass
class TenderDesk:
    book: OrderBook
    members: Membership
    queries: ContractQueries
    improvement: ImprovementStep
    send: Callable[[list[Send]], None]
    ask: Callable[[Purpose, str, float], None]  # start a contracts query
    guard: Callable[..., object]  # the agent's guard: (kind, fn, *args); a failure is counted, not raised
    _next_state: float = 0.0

    def tick(self, now: float) -> None:
        live_caps = self.members.live_caps()
        publish_state = now >= self._next_state
        if publish_state:
            self._next_state = now + STATE_EVERY_S
        for order_id, tender in list(self.book.tenders.items()):
            self.guard("tender.tick", self._tick, order_id, tender, live_caps, now, publish_state)

    def _tick(self, order_id: str, tender: Tender, live_caps: dict[str, Capabilities], now: float,
              publish_state: bool) -> None:
        self.send(tender.tick(now, live_caps, self.members.caps))
        if tender.wants_improvement() and not self.queries.asking("improve", order_id) \
                and order_id not in self.improvement.searching:
            self.guard("improve", self.ask, "improve", order_id, now)
        rec = self.book.record(order_id)
        settled = tender.settled()
        if settled != rec.said_settled:
            # the plan just settled (or unsettled): say so now, not at the next repeat (up to
            # STATE_EVERY_S later): feeders and bench-fleet wait for it
            rec.said_settled = settled
            publish_state = publish_state or settled
        if publish_state and tender.state_worth_repeating(now):
            self.send([Send("news", order_id, tender.state())])

    def auditing(self) -> bool:
        """Whether an audit is due: some tender has open jobs and no audit is in flight."""
        return any(t.open_jobs() for t in self.book.tenders.values()) and not self.queries.asking("audit", "*")

    def audit(self, lists: dict[str, Contracts], now: float) -> None:
        """Every open order this robot tenders, checked against the robots' lists (reconcile)."""
        for order_id, tender in list(self.book.tenders.items()):
            if not tender.open_jobs():
                continue
            before = tender.repairs
            self.send(tender.reconcile(lists, now))
            if tender.suspects:
                kinds = Counter(kind for kind, *_ in tender.suspects)
                log.info("order %s: the audit (%d lists) finds %s; repaired if the next audit agrees", order_id,
                         len(lists), ", ".join(f"{n} {k}" for k, n in sorted(kinds.items())))
            if tender.repairs != before:
                log.warning("order %s: the audit repaired %d discrepancies between its state and what the "
                            "robots hold (%d in all)", order_id, tender.repairs - before, tender.repairs)

    def improve(self, order_id: str, lists: dict[str, Contracts], seed: Callable[[], int], now: float) -> None:
        """The lists of an improvement step are in: search (runtime/improvement.py)."""
        tender = self.book.tender(order_id)
        if tender is None or not tender.wants_improvement():
            return  # the order changed while the lists were on their way; the next step asks again
        self.improvement.start(order_id, tender, lists, self.members.live_caps(), seed, now)

    def improved(self, order_id: str, routes: Routes | None, now: float) -> None:
        """A search came back (``routes``; None: it failed)."""
        self.improvement.finished(order_id, routes, self.book.tender(order_id), now)

    def on_answer(self, msg: ToTender, fleet_ids: frozenset[str], now: float) -> None:
        """A bidder's answer or report, to the order's tender (if this robot tenders it)."""
        tender = self.book.tender(msg.order_id)
        if tender is None:
            return
        match msg:
            case NoBid() if msg.needs_jobs:
                if msg.robot in fleet_ids:
                    # it lacks the order: from now on its calls carry the pool in full, this one too
                    self.book.record(msg.order_id).full_pool_to.add(msg.robot)
                    if tender.cfp is not None and tender.phase == "collecting" and msg.round == tender.round:
                        self.send([Send("inbox", msg.robot, tender.cfp)])
            case Bid() | NoBid():
                tender.on_answer(msg)
            case Confirm():
                self.send(tender.on_confirm(msg, now))
            case Decline():
                tender.on_decline(msg, now)
            case Result():
                self.send(tender.on_result(msg, now))
            case Progress():
                tender.on_progress(msg)

    def report(self) -> None:
        """One summary line per tendered order (read by the benchmarks)."""
        for order_id, t in self.book.tenders.items():
            lat = np.array(t.latencies) if t.latencies else np.zeros(1)
            log.info("STATS order=%s awards=%d rounds=%d messages=%d latency_p50=%.4f latency_p99=%.4f",
                     order_id, t.awards, t.round, t.messages_out, np.percentile(lat, 50), np.percentile(lat, 99))
            # every award's latency and every job's time to settle (first round -> its last
            # confirmation), for bench-fleet's histograms
            log.info("STATS latencies order=%s ms=%s", order_id, ",".join(f"{1000 * x:.1f}" for x in t.latencies))
            zero = t.first_open if t.first_open is not None else 0.0
            log.info("STATS settle order=%s s=%s", order_id,
                     ",".join(f"{t.confirmed_at[j] - zero:.3f}" for j in sorted(t.assigned) if j in t.confirmed_at))
