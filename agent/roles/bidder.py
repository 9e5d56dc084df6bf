"""The bidder: one robot's side of the improved auction (section 3.2.3).

It holds the robot's task list (its contracts, in execution order) and one bid pool per
order being tendered.  On a call for bids it prices every pooled task it is capable of
with the planning core (cheapest insertion + GA re-ordering, bid (14)) and answers its
minimum (15) with its completion times; on an award it adopts the priced list and
confirms.  Every handler is idempotent: a repeated award is confirmed again, a late or
duplicate message for a round already past changes nothing.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tendernet.agent.planning.auction import AuctionParams, BidPool, PricingTiming, price_pool
from tendernet.agent.planning.capability import capable_one
from tendernet.agent.planning.credit import CreditParams
from tendernet.agent.planning.distance import Metric, distance_matrix
from tendernet.agent.planning.ga import GAParams, order_tasks
from tendernet.agent.planning.jobs import job_dwell, job_end, job_route, job_seconds, loaded_factor, node_matrix
from tendernet.agent.planning.polish import polish_routes
from tendernet.agent.planning.problem import TaskList
from tendernet.agent.planning.route import completion_time, route_cost
from tendernet.agent.planning.stop import Deadline, FirstOf, StopCriterion
from tendernet.agent.roles.battery import BatteryGuard
from tendernet.protocol.messages import (
    Award,
    Awarded,
    Bid,
    CallForBids,
    Cancel,
    Confirm,
    Contracts,
    Decline,
    HeldContract,
    JobSpec,
    Msg,
    NoBid,
    OrderState,
)


@dataclass
class RobotSpec:
    id: str
    start: tuple[float, float]
    speed: float
    capabilities: dict[str, float]
    speed_loaded: float | None = None  # inside a job (first pick to place); None: 2/3 of speed (Table 7)


@dataclass
class _Pool:
    version: int
    jobs: dict[str, JobSpec]
    priced: BidPool  # task nodes are local: 1 + len(held) + index into ``order``
    order: list[str]  # job ids in node order
    beyond: list[str] = field(default_factory=list)  # jobs more than a full charge needs (not priced)


# Completed contracts kept (and sent in every Contracts answer), newest last: a long-lived
# robot must not grow without bound; feeders only wait for the orders of the moment.
COMPLETED_KEPT = 1000
# Priced bid pools kept (one per order being tendered to this robot): the least recently
# priced is dropped beyond this; an award for it is then priced again (as after a change).
MAX_POOLS = 64
# Internal route lengths remembered (job id -> metres), the most recent this many.
MAX_INTERNAL = 4096


@dataclass
class Bidder:
    robot: RobotSpec
    metric: Metric
    rng: np.random.Generator
    ga: GAParams = field(default_factory=GAParams)
    auction: AuctionParams = field(default_factory=lambda: AuctionParams(price_top_k=8))
    credit: dict[str, float] = field(default_factory=dict)  # CrV per task kind, as announced
    credit_params: CreditParams = field(default_factory=CreditParams)  # (6)/(7): initial and beta used here
    next_id: Callable[[], str] = field(default=lambda: "m")
    # the held list changed: journal it; False means it could not be (the change that is an
    # award is then undone and declined: a contract the robot cannot journal is not taken)
    on_change: Callable[[list[HeldContract]], bool | None] = field(default=lambda held: None)
    cost_fn: Callable[[np.ndarray], np.ndarray] | None = None  # travel costs (e.g. around shelves)
    # Wall-clock budget for pricing one call for bids, seconds (None = the GA's own stop).
    # A call for bids carries no deadline, so the agent sets this from the fleet's bid
    # deadline: a bid that arrives after the round closed is wasted work.
    pricing_budget_s: float | None = None
    clock: Callable[[], float] = time.monotonic
    # "distance": bids (14) price route lengths; "makespan": completion times in seconds
    # (travel at this robot's speed plus service), which the tenderer scales to distance units
    objective: str = "distance"
    battery: BatteryGuard | None = None  # with a [battery]: no bid for a list it cannot finish above reserve
    held: list[HeldContract] = field(default_factory=list)
    completed: list[HeldContract] = field(default_factory=list)  # done, in order; the last COMPLETED_KEPT
    executing: int = 0  # 1 while the first held job is being executed (stays first)
    version: int = 0
    _pools: dict[str, _Pool] = field(default_factory=dict)
    _next_pool: tuple[str, list[JobSpec]] | None = None  # what prefetch() prices: (order, pool)
    _internal: dict[str, float] = field(default_factory=dict)  # job id -> its internal route length
    # when the last award priced by insertion alone was adopted, the list untidied since (None: tidy)
    untidy_at: float | None = None
    _cost_memo: tuple[tuple, float] | None = None  # (version, start, held) -> the list's route cost
    # (order, job) -> (its spec, capable (4), its service seconds): what pricing asks of each
    # pooled job every round, a third of a re-pricing at 200 jobs; the spec is compared, so a
    # reused id with another job is looked at afresh
    _job_facts: dict[tuple[str, str], tuple[JobSpec, bool, float | None]] = field(default_factory=dict)

    # --- pricing ---------------------------------------------------------------------

    def _dist(self, points: np.ndarray) -> np.ndarray:
        """Travel costs between points: the layout's paths if given, else the fleet's metric."""
        return self.cost_fn(points) if self.cost_fn is not None else distance_matrix(points, metric=self.metric)

    def _node_costs(self, extra: list[JobSpec], among_extra: bool = True) -> np.ndarray:
        """The planning node matrix: the robot (node 0), the held jobs, then ``extra``.

        A job with stops is one node entered at its ``at`` and left from its last stop,
        its internal route folded in (``planning.jobs.node_matrix``, as the planner does).

        ``among_extra`` False: the costs between two ``extra`` jobs are left NaN where the
        metric's matrix is used.  Pricing a pool inserts one pooled job into the list at a
        time (``planning.auction.price_pool``) and never asks them: at 200 pooled jobs and a
        list of 10 they were 90 % of the matrix and a third of a re-pricing.
        """
        jobs = [*[h.job for h in self.held], *extra]
        if not any(j.stops for j in jobs):  # point tasks: the metric's matrix (node_matrix's own
            # case), without one small route array per job (a third of a bid's pricing at 200 jobs)
            points = np.array([self.robot.start, *(j.at for j in jobs)], dtype=np.float64).reshape(-1, 2)
            if among_extra or self.cost_fn is not None or not extra:
                return self._dist(points)
            n, listed = len(points), 1 + len(self.held)
            dist = np.full((n, n), np.nan)
            border = distance_matrix(points[:listed], points, metric=self.metric)  # (listed, n)
            dist[:listed, :] = border
            dist[:, :listed] = border.T  # the metrics are symmetric, bit for bit
            np.fill_diagonal(dist, 0.0)
            return dist
        routes = [np.array([self.robot.start], dtype=np.float64), *[job_route(j.at, j.stops) for j in jobs]]
        dist, internal = node_matrix(self._dist, routes)
        for j, length in zip(jobs, internal[1:].tolist(), strict=True):
            self._remember(j.job_id, length)
        return dist

    def _remember(self, job_id: str, length: float) -> None:
        self._internal.pop(job_id, None)
        self._internal[job_id] = length  # most recent last
        while len(self._internal) > MAX_INTERNAL:  # bounded: a long-lived robot sees many jobs
            self._internal.pop(next(iter(self._internal)))

    def job_s(self, job: JobSpec) -> float:
        """A job's service time as planning counts it: its dwell plus its internal route's
        extra time at the loaded speed (``planning.jobs.job_seconds``)."""
        dwell = job_dwell(job.service_s, job.stops)
        if not job.stops:
            return dwell
        length = self._internal.get(job.job_id)
        if length is None:  # not priced yet (e.g. a resumed journal): its route alone
            length = float(node_matrix(self._dist, [job_route(job.at, job.stops)])[1][0])
            self._remember(job.job_id, length)
        return float(job_seconds(dwell, length, loaded_factor(self.robot.speed, self.robot.speed_loaded)))

    def _list_state(self) -> TaskList:
        """The held list as planning's S_i: the robot is node 0, the held jobs nodes 1..H."""
        h = len(self.held)
        if self.executing and h:
            return TaskList(0, executing=1, pending=np.arange(2, h + 1))
        return TaskList(0, pending=np.arange(1, h + 1))

    def _pricing_stop(self, since: float | None = None) -> StopCriterion | None:
        """The GA's own stop (step 6), or that and the pricing budget, whichever comes first.

        ``since``: when the call for bids was received (default: now); a call that waited
        behind other work gets what is left of the budget, so its bid still beats the
        round's deadline (with nothing left, every task keeps its insertion price)."""
        if self.pricing_budget_s is None:
            return None
        start = self.clock() if since is None else min(since, self.clock())
        return FirstOf(self.ga.stop(), Deadline(start + self.pricing_budget_s, self.clock))

    def current_cost(self) -> float:
        if not self.held:
            return 0.0
        # every call for bids asks (bid (16)'s current time); the list rarely changed since
        key = (self.version, self.robot.start, tuple(id(h) for h in self.held))
        if self._cost_memo is not None and self._cost_memo[0] == key:
            return self._cost_memo[1]
        dist = self._node_costs([])
        cost = route_cost(dist, 0, np.arange(1, len(self.held) + 1))
        self._cost_memo = (key, cost)
        return cost

    def time_for(self, cost: float, jobs: list[JobSpec]) -> float:
        """Completion time of a list of route cost ``cost`` with ``jobs``' dwell, as (16) uses it."""
        return completion_time(cost, self.robot.speed, sum(self.job_s(j) for j in jobs))

    def current_s(self) -> float:
        return self.time_for(self.current_cost(), [h.job for h in self.held])

    def _learn_internal(self, jobs: list[JobSpec]) -> None:
        """Remember the internal route length of every job with stops not yet known (one cost call)."""
        new = [j for j in jobs if j.stops and j.job_id not in self._internal]
        if new:
            internal = node_matrix(self._dist, [job_route(j.at, j.stops) for j in new])[1]
            for j, length in zip(new, internal.tolist(), strict=True):
                self._remember(j.job_id, length)

    def _beyond_battery(self, jobs: list[JobSpec]) -> list[str]:
        """The jobs this robot could not do even on a full charge (``BatteryGuard.beyond_full``)."""
        if self.battery is None or not jobs:
            return []
        self._learn_internal(jobs)
        return [j.job_id for j in jobs if self.battery.beyond_full(j, self._internal.get(j.job_id, 0.0))]

    def _fact(self, order_id: str, job: JobSpec) -> tuple[JobSpec, bool, float | None]:
        key = (order_id, job.job_id)
        fact = self._job_facts.get(key)
        if fact is None or not (fact[0] is job or fact[0] == job):
            fact = self._job_facts[key] = (job, capable_one(self.robot.capabilities, job.requires), None)
            while len(self._job_facts) > MAX_INTERNAL:  # bounded: a long-lived robot sees many jobs
                self._job_facts.pop(next(iter(self._job_facts)))
        return fact

    def _capable_of(self, order_id: str, pool: list[JobSpec]) -> list[JobSpec]:
        """The jobs of ``pool`` this robot is capable of (4)."""
        return [j for j in pool if self._fact(order_id, j)[1]]

    def _seconds_of(self, order_id: str, jobs: list[JobSpec]) -> np.ndarray:
        """Each job's service time as pricing counts it (:meth:`job_s`), remembered."""
        out = np.empty(len(jobs))
        for k, j in enumerate(jobs):
            spec, ok, seconds = self._fact(order_id, j)
            if seconds is None:
                seconds = self.job_s(j)
                self._job_facts[(order_id, j.job_id)] = (spec, ok, seconds)
            out[k] = seconds
        return out

    def _price(self, order_id: str, pool: list[JobSpec], since: float | None = None) -> _Pool:
        mine = self._capable_of(order_id, pool)
        # a job beyond a full battery is, for this robot, like one it lacks the capability for
        beyond = self._beyond_battery(mine)
        if beyond:
            mine = [j for j in mine if j.job_id not in set(beyond)]
        cached = self._pools.get(order_id)
        if cached is not None and cached.version == self.version and all(j.job_id in cached.jobs for j in mine):
            keep = {j.job_id for j in mine}
            for jid in [jid for jid in cached.jobs if jid not in keep]:
                self._drop(cached, jid)
            cached.beyond = beyond
            return cached
        dist = self._node_costs(mine, among_extra=False)
        base = 1 + len(self.held)
        tasks = np.arange(base, base + len(mine))
        cp = self.credit_params
        credit = np.array([self.credit.get(j.kind, cp.initial) for j in mine]) / cp.beta
        timing: PricingTiming = {} if self.objective == "distance" else PricingTiming(
            objective=self.objective, speed=self.robot.speed, ref_speed=1.0,
            dwell=float(sum(self.job_s(h.job) for h in self.held)),
            task_dwell=self._seconds_of(order_id, mine))
        priced = price_pool(dist, self._list_state(), tasks, credit, self.rng, self.ga, self.auction,
                            stop=self._pricing_stop(since), **timing)
        entry = _Pool(self.version, {j.job_id: j for j in mine}, priced, [j.job_id for j in mine], beyond)
        self._pools.pop(order_id, None)
        self._pools[order_id] = entry  # most recent last
        while len(self._pools) > MAX_POOLS:  # bounded: a stream of calls for bids cannot grow memory
            self._pools.pop(next(iter(self._pools)))
        return entry

    def _drop(self, pool: _Pool, job_id: str) -> None:
        if job_id in pool.jobs:
            node = 1 + len(self.held) + pool.order.index(job_id)
            pool.priced.drop(node)
            del pool.jobs[job_id]

    # --- handlers ----------------------------------------------------------------------

    def on_cfp(self, cfp: CallForBids, received_at: float | None = None) -> Msg:
        priced = self._price(cfp.order_id, cfp.pool, received_at)
        k = priced.priced.best()
        now_s = self.current_s()
        beyond = priced.beyond
        if k is None:
            return NoBid(sender=self.robot.id, msg_id=self.next_id(), order_id=cfp.order_id, round=cfp.round,
                         robot=self.robot.id, current_s=now_s, beyond_battery=beyond,
                         reason="battery: every capable job needs more than a full charge" if beyond
                         else "no capable task in the pool")
        node = int(priced.priced.tasks[k])
        job_id = priced.order[node - 1 - len(self.held)]
        jobs = [h.job for h in self.held] + [priced.jobs[job_id]]
        new_cost = float(priced.priced.new_costs[k])
        if self.battery is not None and not self.battery.affords(new_cost, jobs):
            return NoBid(sender=self.robot.id, msg_id=self.next_id(), order_id=cfp.order_id, round=cfp.round,
                         robot=self.robot.id, current_s=now_s, beyond_battery=beyond,
                         reason="battery: would end below the reserve")
        return Bid(sender=self.robot.id, msg_id=self.next_id(), order_id=cfp.order_id, round=cfp.round,
                   robot=self.robot.id, job_id=job_id, bid=float(priced.priced.bids[k]), new_cost=new_cost,
                   completion_s=self.time_for(new_cost, jobs), current_s=now_s, beyond_battery=beyond)

    def holds_any(self, order_id: str) -> bool:
        return any(h.order_id == order_id for h in self.held)

    def holds(self, order_id: str, job_id: str) -> bool:
        return any(h.order_id == order_id and h.job.job_id == job_id for h in self.held)

    def on_award(self, award: Award, tenderer_ok: bool = True, now: float | None = None) -> Msg:
        """Adopt the job into the list (re-ordered as priced) and confirm; or decline.

        ``now``: the caller's clock (default this bidder's), for :meth:`tidy_if_quiet`."""
        job = award.job
        if self.holds(award.order_id, job.job_id):
            return self._confirm(award)
        if not tenderer_ok:
            return self._decline(award, "not the tenderer of this order")
        if not capable_one(self.robot.capabilities, job.requires):
            return self._decline(award, "not capable")
        if self._beyond_battery([job]):  # a transfer the improvement step proposed, or a stale award
            return self._decline(award, "battery: needs more than a full charge")
        fresh = self._in_fresh_pool(award)
        pool = self._price(award.order_id, [job]) if not fresh else self._pools[award.order_id]
        node = 1 + len(self.held) + pool.order.index(job.job_id)
        k = int(np.flatnonzero(pool.priced.tasks == node)[0])
        if self.battery is not None and not self.battery.affords(float(pool.priced.new_costs[k]),
                                                                 [*(h.job for h in self.held), job]):
            return self._decline(award, "battery: would end below the reserve")  # a transfer, or charge fell
        order = pool.priced.orders[k]
        before = list(self.held)
        by_node = {i + 1: h for i, h in enumerate(self.held)}
        new = HeldContract(order_id=award.order_id, job=job, tenderer=award.sender)
        self._next_pool = (award.order_id, [j for jid, j in pool.jobs.items() if jid != job.job_id])
        head = [self.held[0]] if self.executing and self.held else []
        self.held = head + [new if int(n) == node else by_node[int(n)] for n in order]
        if award.planned:  # a transfer: the list the improvement step searched, in its order
            self._follow(award.order_id, award.planned)
            self.untidy_at = None
        elif not fresh:  # a changed list: nobody priced this order, so tidy it
            self._tidy()
        elif self.pricing_budget_s == 0:
            # priced by cheapest insertion only: tidied once the auction leaves it time (quiet
            # from this, the latest award: tidy_if_quiet), or before its head is executed;
            # not now, on the round's path
            self.untidy_at = self.clock() if now is None else now
        if not self._changed():
            self.held = before  # not journaled: not taken (the tenderer awards it elsewhere)
            self._changed()
            return self._decline(award, "cannot journal the contract (its journal's disk is full or read-only)")
        return self._confirm(award)

    def tidy_if_quiet(self, now: float, quiet_s: float) -> bool:
        """Tidy a list of insertions (2-opt, or-opt) once no award came for ``quiet_s``; returns
        whether the list changed.  ``quiet_s`` 0: now (the executor is about to start its head).

        Insertion prices keep the auction's rounds short (the tenderer's improvement step
        re-plans every list afterwards, for an order alone in the fleet); a robot whose list
        mixes orders gets no such step, and this keeps its list locally optimal instead.
        """
        if self.untidy_at is None or now - self.untidy_at < quiet_s:
            return False
        self.untidy_at = None
        before = [id(h) for h in self.held]
        self._tidy()
        if [id(h) for h in self.held] == before:
            return False
        self._changed()
        return True

    def prefetch(self, order_id: str) -> None:
        """Price now what the next call for bids of ``order_id`` most likely holds: the pool of
        the award just adopted, less its job.  A round's winner is the one bidder whose prices
        all changed, and the next round waits for its bid; priced while its confirmation
        travels, the bid is ready when the call comes (an award of a transfer prices no pool)."""
        nxt, self._next_pool = self._next_pool, None
        if nxt is not None and nxt[0] == order_id and nxt[1]:
            self._price(order_id, nxt[1])

    def _in_fresh_pool(self, award: Award) -> bool:
        pool = self._pools.get(award.order_id)
        return pool is not None and pool.version == self.version and award.job.job_id in pool.jobs

    def on_awarded(self, news: Awarded) -> None:
        pool = self._pools.get(news.order_id)
        if pool is None:
            return
        for job_id, robot in news.awarded.items():
            if robot != self.robot.id:  # its own stay priced: the award adopted them
                self._drop(pool, job_id)

    def on_state(self, state: OrderState) -> bool:
        """Drop jobs of this order that the tenderer's state gives to another robot.

        Only an explicit other holder counts: a job still in the state's pool, or one whose
        award is out to this robot, may be one it just confirmed, the confirmation on its way.
        """
        me = self.robot.id
        stale = [h.job.job_id for h in self.held if h.order_id == state.order_id
                 and state.assigned.get(h.job.job_id, me) != me and state.pending.get(h.job.job_id) != me]
        changed = False
        for job_id in stale:
            changed |= self.on_cancel(Cancel(sender=state.sender, msg_id=state.msg_id, order_id=state.order_id,
                                             job_id=job_id, robot=self.robot.id))
        planned = state.planned.get(me)
        if planned and self._follow(state.order_id, planned):  # the step's order, when no job moved too
            self.untidy_at = None
            self._changed()
            changed = True
        return changed

    def on_cancel(self, cancel: Cancel) -> bool:
        """The tenderer withdrew a contract; returns whether the list changed."""
        before = len(self.held)
        keep_head = self.executing and self.held and self.held[0].order_id == cancel.order_id \
            and self.held[0].job.job_id == cancel.job_id
        self.held = [h for h in self.held if not (h.order_id == cancel.order_id and h.job.job_id == cancel.job_id)]
        if keep_head:
            self.executing = 0
        if len(self.held) != before:
            if cancel.planned:  # a transfer's giver: what it keeps, in the order the step planned
                self._follow(cancel.order_id, cancel.planned)
            else:
                self._reorder()
            self._changed()
            return True
        return False

    def _follow(self, order_id: str, planned: list[str]) -> bool:
        """Put this order's jobs in the list in ``planned``'s order, in the places they hold
        (returns whether any moved).

        Jobs ``planned`` does not name (of other orders, or still to be transferred away)
        keep their places, and so does the executing head; once every transfer of the step
        is done, the list is exactly the planned one.  Ids it names that this robot does not
        hold, or names twice, change nothing.
        """
        rank: dict[str, int] = {}
        for k, job_id in enumerate(planned):
            rank.setdefault(job_id, k)
        rest = self.held[self.executing:]
        slots = [i for i, h in enumerate(rest) if h.order_id == order_id and h.job.job_id in rank]
        moved = False
        for i, h in zip(slots, sorted((rest[i] for i in slots), key=lambda h: rank[h.job.job_id]), strict=True):
            moved |= rest[i] is not h
            rest[i] = h
        self.held = self.held[: self.executing] + rest
        return moved

    def _reorder(self) -> None:
        """After a job left, let the GA re-order what remains (seeded with the current order)."""
        h = len(self.held)
        if h - self.executing < 3:
            return
        dist = self._node_costs([])
        tl = self._list_state()
        res = order_tasks(dist, np.array([tl.anchor]), tl.pending[None, :], self.rng, self.ga)
        head = self.held[: self.executing]
        self.held = head + [self.held[int(node) - 1] for node in res.orders[0]]
        self._tidy()

    def _tidy(self) -> None:
        """Descend the open list with 2-opt and or-opt (the improvement step's own-list moves).

        After a transfer the tenderer's improvement step planned this list in an order the
        GA, seeded with one insertion, does not always find again: measured at 10 robots x
        200 jobs, the plan the robots ended with was 3 % later than the one searched.
        """
        h = len(self.held)
        if h - self.executing < 3:
            return
        tl = self._list_state()
        routes = polish_routes(self._node_costs([]), [tl.anchor], [tl.pending], np.ones((1, h), dtype=bool),
                               1, self.rng, retender_rounds=0)
        head = self.held[: self.executing]
        self.held = head + [self.held[int(node) - 1] for node in routes[0]]

    def contracts(self, tendering: list[str] | None = None) -> Contracts:
        """What this robot holds: the completed contracts (done) then the open list, in order."""
        return Contracts(sender=self.robot.id, msg_id=self.next_id(), robot=self.robot.id,
                         contracts=[*self.completed, *self.held], credit=dict(self.credit),
                         tendering=list(tendering or []), executing=self.executing if self.held else 0)

    def start_executing(self) -> HeldContract:
        """The head of the list starts: it stays first from now on (prices change, so caches go)."""
        self.executing = 1
        self._changed()
        return self.held[0]

    def stop_executing(self) -> None:
        """The running contract was withdrawn or stopped: nothing is being executed now."""
        if self.executing:
            self.executing = 0
            self._changed()

    def _take(self, contract: HeldContract) -> bool:
        for k, h in enumerate(self.held):
            if h is contract or (h.order_id == contract.order_id and h.job.job_id == contract.job.job_id):
                del self.held[k]
                return True
        return False

    def complete(self, contract: HeldContract) -> None:
        """A contract was executed: the robot now stands where its job ends (its last stop)."""
        if self._take(contract):
            self.completed.append(HeldContract(order_id=contract.order_id, job=contract.job,
                                               tenderer=contract.tenderer, done=True))
            del self.completed[:-COMPLETED_KEPT]
        self.robot.start = job_end(contract.job.at, contract.job.stops)
        self.executing = 0
        self._changed()

    def forget_order(self, order_id: str) -> None:
        """The agent forgot a finished order: its completed contracts need not be told any more.

        They are kept only while some tenderer may still audit the order (a restarted or
        succeeding tenderer must not re-tender what was done), and every peer forgets an
        order only once its tenderer said it is done or after the long retention.
        """
        if any(h.order_id == order_id for h in self.completed):
            self.completed = [h for h in self.completed if h.order_id != order_id]

    def fail(self, contract: HeldContract, position: tuple[float, float] | None = None) -> None:
        """A contract failed: it goes (back to its tenderer); the robot stays where it is."""
        self._take(contract)
        if position is not None:
            self.robot.start = position
        self.executing = 0
        self._changed()

    def moved_to(self, position: tuple[float, float]) -> None:
        """The robot stands elsewhere with an empty list (it went to charge): price from there."""
        self.robot.start = position
        self._changed()

    def _changed(self) -> bool:
        """The list changed: prices are stale, the journal is written; False if it could not be."""
        self.version += 1
        self._pools.clear()  # every cached price assumed the old list
        return self.on_change(list(self.held)) is not False

    def _confirm(self, award: Award) -> Confirm:
        return Confirm(sender=self.robot.id, msg_id=self.next_id(), order_id=award.order_id, round=award.round,
                       robot=self.robot.id, job_id=award.job.job_id)

    def _decline(self, award: Award, reason: str) -> Decline:
        return Decline(sender=self.robot.id, msg_id=self.next_id(), order_id=award.order_id, round=award.round,
                       robot=self.robot.id, job_id=award.job.job_id, reason=reason)
