"""The improved auction with a task pool and bid pools, formulas (14)-(17), section 3.2.3.

The same functions serve the offline planner (:func:`run_auction`) and every bidder and
tenderer of the runtime: :func:`price_pool` is what a bidder computes on a call for bids,
:func:`score_bids` is what a tenderer computes on the answers.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal, TypedDict

import numpy as np
from numpy.typing import ArrayLike

from tendernet.agent.planning.ga import GAParams, order_tasks
from tendernet.agent.planning.problem import TaskList
from tendernet.agent.planning.route import cheapest_insertion, insert_each
from tendernet.agent.planning.stop import StopCriterion


@dataclass(frozen=True)
class AuctionParams:
    """Weights of (14) and (17); Table 6 / section 4.2.2 set all of them to 0.5."""

    pressure_weight: float = 0.5  # alpha of (14): the bidder's own load C(i, S + t_j) / n
    extra_weight: float = 0.5  # beta of (14): the extra loss C(i, S + t_j) - C(i, S)
    credit_weight: float = 0.5  # gamma of (14)
    score_weight: float = 0.5  # v of (17): bid vs. the fleet makespan increment (16)
    credit_applies_to: Literal["bracket", "extra"] = "bracket"  # default reading of (14)
    price_top_k: int | None = None  # GA-price only the k best insertion prices; None = all
    # awards one round may make (see select_awards); 1 = the paper's protocol, one task per round
    awards_per_round: int = 1

    def __post_init__(self) -> None:
        for name in ("pressure_weight", "extra_weight", "credit_weight", "score_weight"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} outside [0, 1] not understood ({getattr(self, name)}).")
        if self.credit_applies_to not in ("bracket", "extra"):
            raise ValueError(f"credit_applies_to not 'bracket' or 'extra' not understood ({self.credit_applies_to!r}).")
        if self.price_top_k is not None and self.price_top_k < 1:
            raise ValueError(f"price_top_k < 1 not understood ({self.price_top_k}).")
        if self.awards_per_round < 1:
            raise ValueError(f"awards_per_round < 1 not understood ({self.awards_per_round}).")


def bid_value(new_cost: ArrayLike, old_cost: ArrayLike, n_after: ArrayLike, credit_norm: ArrayLike,
              params: AuctionParams) -> np.ndarray:
    """Formula (14): [alpha * C(S+t)/n + beta * (C(S+t) - C(S))] * (1 - gamma * CrV*)."""
    new_cost = np.asarray(new_cost, dtype=np.float64)
    pressure = params.pressure_weight * new_cost / n_after
    extra = params.extra_weight * (new_cost - old_cost)
    trust = 1.0 - params.credit_weight * np.asarray(credit_norm, dtype=np.float64)
    if params.credit_applies_to == "extra":
        return pressure + extra * trust
    return (pressure + extra) * trust


def makespan_increment(new_time: ArrayLike, fleet_makespan: float) -> np.ndarray:
    """Formula (16): f_t = D(r_i, S_i + t_k) - D(r, S) if positive, else 0."""
    return np.maximum(np.asarray(new_time, dtype=np.float64) - fleet_makespan, 0.0)


def score(bid: ArrayLike, increment: ArrayLike, params: AuctionParams) -> np.ndarray:
    """Formula (17): Core_i = v * Bid_i + (1 - v) * f_t; the lowest score wins."""
    return params.score_weight * np.asarray(bid) + (1.0 - params.score_weight) * np.asarray(increment)


@dataclass
class BidPool:
    """One bidder's priced pool: for each task, the bid (14) and the list it would adopt."""

    tasks: np.ndarray  # (T,) task nodes
    bids: np.ndarray  # (T,)
    new_costs: np.ndarray  # (T,) C(i, S + t_j)
    orders: np.ndarray  # (T, L + 1) the re-ordered pending list including t_j

    def drop(self, task: int) -> None:
        keep = self.tasks != task
        self.tasks, self.bids = self.tasks[keep], self.bids[keep]
        self.new_costs, self.orders = self.new_costs[keep], self.orders[keep]

    def best(self) -> int | None:
        """Formula (15): index of the bidder's minimum bid, or None for an empty pool."""
        return None if self.tasks.size == 0 else int(np.argmin(self.bids))


class PricingTiming(TypedDict, total=False):
    """:func:`price_pool`'s keywords for the makespan objective (none for the distance: its defaults)."""

    objective: str
    speed: float
    ref_speed: float
    dwell: float
    task_dwell: np.ndarray | None


def price_pool(
    dist: np.ndarray,
    tl: TaskList,
    tasks: np.ndarray,
    credit_norm: np.ndarray,
    rng: np.random.Generator,
    ga: GAParams,
    params: AuctionParams,
    stop: StopCriterion | None = None,
    *,
    objective: str = "distance",
    speed: float = 1.0,
    ref_speed: float = 1.0,
    dwell: float = 0.0,
    task_dwell: np.ndarray | None = None,
) -> BidPool:
    """A bidder prices every task of the pool (section 3.2.3, step 2, first bullet).

    For each task t_j: cheapest insertion into the pending list, then the GA re-orders
    the whole pending list with t_j (the executing task, the anchor, stays first); the
    bid is (14).  With ``price_top_k`` only that many of the cheapest insertions go
    through the GA; the rest keep their insertion price, an upper bound of what the GA
    would give.

    ``tl`` is the robot's list S_i (its anchor, the cost committed before it and the
    pending tasks); ``credit_norm`` is CrV* per task.  ``stop`` (e.g. a bidder's
    deadline) replaces the GA's own stop (``ga.stop()``): if it already holds before the
    GA starts, no task is GA-priced and every task keeps its insertion price; if it hits
    during the run, a GA-priced task keeps the better of the GA's best order so far and
    its insertion, so the insertion price stays the upper bound.

    ``objective``: under ``"distance"`` the costs C(i, S) of (14) are route lengths (8);
    under ``"makespan"`` they are completion times in distance-equivalent units,
    ``ref_speed * (C / speed + dwell)``, ``dwell`` the service time of the open list and
    ``task_dwell`` (T,) that of each pooled task (``ref_speed`` = 1: seconds).  The GA
    orders by length either way: one robot's completion time grows with its route length.
    """
    anchor, committed = tl.anchor, tl.committed(dist)
    pending = np.asarray(tl.pending, dtype=np.intp)
    n_open = len(tl.open_tasks())
    tasks = np.asarray(tasks, dtype=np.intp)
    length = pending.size + 1
    old_cost = tl.cost(dist)
    if tasks.size == 0:
        return BidPool(tasks, np.zeros(0), np.zeros(0), np.zeros((0, length), dtype=np.intp))
    pos, extra = cheapest_insertion(dist, anchor, pending, tasks)
    new_costs = old_cost + extra
    orders = insert_each(pending, pos, tasks)
    if objective == "makespan":
        extra_dwell = np.zeros(tasks.size) if task_dwell is None else np.asarray(task_dwell, dtype=np.float64)

        def price(costs: np.ndarray) -> np.ndarray:
            new_t = ref_speed * (costs / speed + dwell + extra_dwell)
            return bid_value(new_t, ref_speed * (old_cost / speed + dwell), n_open + 1, credit_norm, params)
    else:
        def price(costs: np.ndarray) -> np.ndarray:
            return bid_value(costs, old_cost, n_open + 1, credit_norm, params)
    bids = price(new_costs)
    if length >= 3 and ga.generations > 0 and (stop is None or not stop(0, np.zeros(tasks.size, dtype=np.intp))):
        k = tasks.size if params.price_top_k is None else min(params.price_top_k, tasks.size)
        pick = np.argsort(bids, kind="stable")[:k]
        res = order_tasks(dist, np.full(k, anchor), orders[pick], rng, ga,
                          base_costs=np.full(k, old_cost - committed), stop=stop)
        ga_costs = res.costs + committed
        # Without a stop the GA ran its full course: its order is the price (bit-identical
        # to the paper's procedure).  Cut short, it may not have caught up with the
        # insertion it was seeded with (the paper's seeding omits it): keep the better.
        better = np.ones(k, dtype=bool) if stop is None else ga_costs < new_costs[pick]
        orders[pick[better]] = res.orders[better]
        new_costs[pick[better]] = ga_costs[better]
        bids = price(new_costs)
    return BidPool(tasks, bids, new_costs, orders)


def score_bids(
    bids: np.ndarray, new_times: np.ndarray, fleet_makespan: float, params: AuctionParams
) -> np.ndarray:
    """The tenderer's evaluation: formula (17) with the increment (16) per bidder."""
    return score(bids, makespan_increment(new_times, fleet_makespan), params)


def select_awards(jobs: Sequence[str] | Sequence[int] | np.ndarray, prices: np.ndarray, new_times: np.ndarray,
                  fleet_makespan: float, params: AuctionParams, limit: int | None = None) -> list[int]:
    """The bids one round awards, in award order: formula (17) applied greedily.

    Each bidder answers with one bid (15), so the bids come from distinct robots; they may
    name the same job.  The best-scored bid (17) wins, as in the paper; then, up to
    ``limit`` (default ``params.awards_per_round``) awards, the best of the remaining bids
    on other jobs, its increment (16) counted against the fleet makespan *after* the awards
    already made (the winner's completion time may have raised it).  This is what the next
    rounds of the one-award protocol would decide, as long as no bidder affected by an
    award made so far would have out-bid them: a winner's own next bid (its list changed)
    and a bidder whose job was taken (its next-best job) are not known until they price
    again, so they wait for the next round.

    ``jobs[i]``, ``prices[i]`` (bids (14) in distance units) and ``new_times[i]`` (the
    bidder's completion time with the job, same units) describe bid i.
    """
    k = params.awards_per_round if limit is None else limit
    prices = np.asarray(prices, dtype=np.float64)
    new_times = np.asarray(new_times, dtype=np.float64)
    left = np.ones(prices.size, dtype=bool)
    span = float(fleet_makespan)
    out: list[int] = []
    job_of = list(jobs)
    while len(out) < k and left.any():
        scores = np.where(left, score_bids(prices, new_times, span, params), np.inf)
        w = int(np.argmin(scores))
        out.append(w)
        span = max(span, float(new_times[w]))
        left &= np.array([j != job_of[w] for j in job_of], dtype=bool)
    return out
