"""The improvement step of an allocated order, as the tenderer's agent runs it.

Once an order is allocated its tenderer asks every robot for its list (a contracts
query), builds the transfer search over them (roles/improve.py), runs it off the loop
(runtime/improver.py) within a budget, and hands the transfers of a better plan to the
order's tender (which awards and cancels them one by one).  This module keeps the
searches in flight and decides whether what came back is still worth applying: not if
somebody did not answer (the plan stays), not if the order was allocated again meanwhile
(the search was on an old plan; the tender asks again), not if it does not improve on
the plan as it stands (:func:`~tendernet.agent.roles.improve.improves_on`).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tendernet.agent.planning.distance import Metric
from tendernet.agent.roles.improve import (
    TransferSearch,
    improves_on,
    planned_lists,
    search_key,
    transfer_search,
    transfers_of,
)
from tendernet.agent.runtime.improver import Improver, Routes
from tendernet.agent.runtime.orderbook import Tender
from tendernet.protocol.messages import Capabilities, Contracts

log = logging.getLogger("tendernet.agent")

# The search runs in a worker process for at most this long of processor time (and twice
# it of wall time), plus this much per job of the order; the best plan found by then is the
# one transferred.  Measured at 10 robots x 200 jobs in-process from the auction's plan:
# +4.1 % of the makespan after 1 s, -1.6 % after 2 s, -1.8 % after 3 s and no further (vs
# the planner's 31.17).
IMPROVE_BUDGET_S, IMPROVE_BUDGET_PER_JOB_S, IMPROVE_BUDGET_MAX_S = 1.0, 0.01, 6.0


def budget_for(jobs: int) -> float:
    return min(IMPROVE_BUDGET_MAX_S, IMPROVE_BUDGET_S + IMPROVE_BUDGET_PER_JOB_S * jobs)


@dataclass
class ImprovementStep:
    """The searches in flight, per order: (search, the plan it was made on, when it began)."""

    improver: Improver
    metric: Metric
    cost_fn: Callable[..., np.ndarray] | None = None
    searching: dict[str, tuple[TransferSearch, dict[str, str], float]] = field(default_factory=dict)

    def start(self, order_id: str, tender: Tender, lists: dict[str, Contracts], live_caps: dict[str, Capabilities],
              seed: Callable[[], int], now: float) -> None:
        """The lists came back: search, or leave the plan as it is (somebody did not answer;
        nothing to search).  ``seed()`` is drawn only for a search that is submitted (it comes
        from the bidder's generator: a draw for nothing would change its later prices)."""
        if set(lists) < set(live_caps):
            tender.start_transfers([], now)
            return
        search = transfer_search(order_id, live_caps, lists, self.metric, cost_fn=self.cost_fn,
                                 objective=tender.objective)
        if search is None:
            tender.start_transfers([], now)
            return
        self.searching[order_id] = (search, dict(tender.assigned), now)
        self.improver.submit(order_id, search, seed(), budget_for(len(search.job_ids)))

    def failures(self) -> list[str]:
        """Why searches failed since last asked (the worker died, ...)."""
        out = list(self.improver.failures)
        self.improver.failures.clear()
        return out

    def finished(self, order_id: str, routes: Routes | None, tender: Tender | None, now: float) -> None:
        """The search came back (``routes``; None: it failed): its transfers go to ``tender``
        if the order is still as it was searched."""
        entry = self.searching.pop(order_id, None)
        if entry is None or tender is None or not tender.wants_improvement():
            return  # forgotten, stepped down, or the order changed meanwhile (it asks again once allocated)
        search, assigned, t0 = entry
        if tender.assigned != assigned:
            return  # allocated again after a change: the search was on an old plan; the next step asks again
        transfers: list[tuple[str, str, str]] = []
        planned: dict[str, list[str]] | None = None
        if routes is not None and improves_on(search, routes):
            # the planned lists also when no job moves: an order within the lists may be the gain
            transfers, planned = transfers_of(search, routes), planned_lists(search, routes)
        if routes is not None:
            log.info("order %s: improvement step proposes %d transfers (%.2f s, off the loop): %s %.3f -> %.3f",
                     order_id, len(transfers), now - t0, search.objective, search_key(search, search.current)[0],
                     search_key(search, routes)[0])
        tender.start_transfers(transfers, now, planned)
