"""In-process allocation: the improved auction over dynamic waves, and the two baselines.

Everything here is pure: a :class:`Problem`, parameters and a seeded generator in,
routes out.  The runtime's agents run the same steps distributed over Zenoh.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TypedDict

import numpy as np

from tendernet.agent.planning.auction import AuctionParams, BidPool, PricingTiming, price_pool, select_awards
from tendernet.agent.planning.capability import eligible_bidders
from tendernet.agent.planning.credit import CreditParams, CreditTable, credit_bid
from tendernet.agent.planning.ga import GAParams
from tendernet.agent.planning.objective import check_objective
from tendernet.agent.planning.polish import polish_routes
from tendernet.agent.planning.problem import Problem, TaskList
from tendernet.agent.planning.route import completion_time, route_cost


@dataclass
class Allocation:
    """Routes per robot (node ids, in visiting order) and tasks nobody could take."""

    routes: list[list[int]]
    unassigned: list[int]  # task indices (0-based)
    credit: CreditTable
    waves: list[list[list[int]]] = field(default_factory=list)  # routes after each wave
    rounds: int = 0  # auction rounds (up to AuctionParams.awards_per_round awards each)


def _waves(problem: Problem) -> list[np.ndarray]:
    return [np.flatnonzero(problem.wave == w) for w in np.unique(problem.wave)]


def _drop_incapable(problem: Problem, tasks: np.ndarray, unassigned: list[int]) -> np.ndarray:
    """Section 3.1 step 2: a task with an empty bidder list is dropped and reported."""
    ok = problem.capable[:, tasks].any(axis=0)
    unassigned.extend(int(t) for t in tasks[~ok])
    return tasks[ok]


def _release_wave(problem: Problem, lists: list[TaskList], credit: CreditTable, first: bool) -> None:
    """What happens to the robots' lists when the next wave is released."""
    if first:
        return
    for tl in lists:
        if problem.waves_after == "completed":
            for node in tl.complete_all():  # feedback (7) from the executed contracts
                credit.record(tl.robot, problem.task_kind[problem.task_of(node)], True)
        else:
            tl.start_executing()


def list_time(problem: Problem, tl: TaskList, cost: float) -> float:
    """Time to finish the open list, in distance-equivalent units at the fleet's mean speed.

    (16) compares completion times; with equal speeds and no dwell this is the distance,
    as in the paper, and it stays comparable with the bid (14) when speeds differ.
    """
    ref = float(problem.speed.mean())
    dwell = float(problem.service[[problem.task_of(n) for n in tl.open_tasks()]].sum())
    return completion_time(cost, problem.speed[tl.robot], dwell) * ref


def committed_time(problem: Problem, tl: TaskList) -> float:
    """Time a robot has spent or committed before its re-orderable list: the completed
    tasks of earlier waves and the executing one (travel at its speed, and their dwell)."""
    fixed = [*tl.done, *([] if tl.executing is None else [tl.executing])]
    if not fixed:
        return 0.0
    length = route_cost(problem.dist, tl.robot, fixed)
    dwell = float(problem.service[[problem.task_of(n) for n in fixed]].sum())
    return float(completion_time(length, problem.speed[tl.robot], dwell))


def improved_auction_wave(
    problem: Problem,
    lists: list[TaskList],
    task_pool: np.ndarray,
    credit: CreditTable,
    rng: np.random.Generator,
    ga: GAParams,
    params: AuctionParams,
    objective: str = "distance",
) -> int:
    """Allocate one wave's task pool by repeated rounds of (14)-(17); returns the rounds.

    A round awards up to ``params.awards_per_round`` bids (:func:`select_awards`; 1 = the
    paper's protocol), as the runtime's tenderer does with its fleet's setting.

    Under ``"makespan"`` the bids (14) price completion times, not lengths (see
    :func:`~tendernet.agent.planning.auction.price_pool`); (16)-(17) are the same.
    """
    dist = problem.dist
    pool = [problem.node(int(t)) for t in task_pool]
    bid_pools: dict[int, BidPool] = {}
    ref = float(problem.speed.mean())
    rounds = 0
    while pool:
        pool_arr = np.array(pool, dtype=np.intp)
        for tl in lists:  # only stale pools are re-priced: the winner's, and at the start
            if tl.robot in bid_pools:
                continue
            mine = pool_arr[problem.capable[tl.robot, pool_arr - problem.n_robots]]
            kinds = [problem.task_kind[problem.task_of(n)] for n in mine]
            timing: PricingTiming = {} if objective == "distance" else PricingTiming(
                objective=objective, speed=float(problem.speed[tl.robot]), ref_speed=ref,
                dwell=float(problem.service[[problem.task_of(n) for n in tl.open_tasks()]].sum()),
                task_dwell=problem.service[mine - problem.n_robots])
            bid_pools[tl.robot] = price_pool(dist, tl, mine, credit.normalised(kinds)[tl.robot], rng, ga, params,
                                             **timing)
        fleet_makespan = max(list_time(problem, tl, tl.cost(dist)) for tl in lists)
        bidders, bids, times, picks = [], [], [], []
        for tl in lists:
            bp = bid_pools[tl.robot]
            k = bp.best()
            if k is None:
                continue
            dwell_new = problem.service[problem.task_of(int(bp.tasks[k]))] * ref
            bidders.append(tl.robot)
            bids.append(bp.bids[k])
            times.append(list_time(problem, tl, bp.new_costs[k]) + dwell_new)
            picks.append(k)
        if not bidders:  # nobody can take what is left (cannot happen after the capability drop)
            break
        jobs = [int(bid_pools[r].tasks[k]) for r, k in zip(bidders, picks, strict=True)]
        adopt = [bid_pools[r].orders[k].copy() for r, k in zip(bidders, picks, strict=True)]
        for w in select_awards(jobs, np.array(bids), np.array(times), fleet_makespan, params):
            winner, task = bidders[w], jobs[w]
            lists[winner].pending = adopt[w]  # the winner adopts its list
            pool.remove(task)
            for other in bid_pools.values():  # all bidders drop the awarded task
                other.drop(task)
            del bid_pools[winner]
        rounds += 1
    return rounds


class _PolishTiming(TypedDict, total=False):
    """:func:`polish_routes`' keywords for the makespan objective (none for the distance: its defaults)."""

    objective: str
    speed: np.ndarray
    service: np.ndarray
    offset: np.ndarray


def allocate_improved(
    problem: Problem,
    rng: np.random.Generator,
    ga: GAParams = GAParams(),
    params: AuctionParams = AuctionParams(),
    credit_params: CreditParams = CreditParams(),
    polish: bool = True,
    objective: str = "distance",
) -> Allocation:
    """AGA-CNP (or SGA-CNP with an SGA ``ga``): the improved auction, wave after wave.

    With ``polish`` each wave ends with the improvement step of :mod:`polish`
    (own-list 2-opt / or-opt, exchanges between bidders, re-tendering of clusters);
    without it this is the paper's procedure alone.  ``objective`` (``"distance"`` or
    ``"makespan"``, :mod:`~tendernet.agent.planning.objective`) is what the bids (14)
    price and what the improvement step minimises.
    """
    objective = check_objective(objective)
    lists = [TaskList(i) for i in range(problem.n_robots)]
    credit = CreditTable(problem.n_robots, credit_params.initial, credit_params.xi, credit_params.beta)
    unassigned: list[int] = []
    snapshots, rounds = [], 0
    for w, tasks in enumerate(_waves(problem)):
        _release_wave(problem, lists, credit, first=w == 0)
        tasks = _drop_incapable(problem, tasks, unassigned)
        rounds += improved_auction_wave(problem, lists, tasks, credit, rng, ga, params, objective)
        if polish:
            timing: _PolishTiming = {} if objective == "distance" else _PolishTiming(
                objective=objective, speed=problem.speed, service=problem.service,
                offset=np.array([committed_time(problem, tl) for tl in lists]))
            new_pending = polish_routes(
                problem.dist, [tl.anchor for tl in lists], [tl.pending for tl in lists],
                problem.capable, problem.n_robots, rng, internal=problem.internal, **timing)
            for tl, pend in zip(lists, new_pending, strict=True):
                tl.pending = np.asarray(pend, dtype=np.intp)
        snapshots.append([tl.full_route() for tl in lists])
    return Allocation([tl.full_route() for tl in lists], sorted(unassigned), credit, snapshots, rounds)


def allocate_traditional_auction(problem: Problem) -> Allocation:
    """Baseline of Fig. 10a: tasks in id order, each appended to the robot it costs least.

    No re-ordering and no credit; capability (4) still filters the bidders.
    """
    dist = problem.dist
    routes: list[list[int]] = [[] for _ in range(problem.n_robots)]
    tail = list(range(problem.n_robots))
    unassigned: list[int] = []
    snapshots = []
    for tasks in _waves(problem):
        for t in tasks:
            node = problem.node(int(t))
            eligible = eligible_bidders(problem.capable, int(t))
            if eligible.size == 0:
                unassigned.append(int(t))
                continue
            r = int(eligible[np.argmin(dist[np.array(tail)[eligible], node])])
            routes[r].append(node)
            tail[r] = node
        snapshots.append([list(r) for r in routes])
    credit = CreditTable(problem.n_robots, 0.0, 0.0, 1.0)
    return Allocation(routes, sorted(unassigned), credit, snapshots, problem.n_tasks)


def allocate_contract_net(
    problem: Problem, credit_params: CreditParams = CreditParams()
) -> Allocation:
    """The improved *traditional* contract net of section 3.1, simulated in time.

    Tasks are offered one at a time in id order; only capable (4) and idle robots receive
    the call for bids (a busy robot rejects it); each bids (6), its travel cost from where
    it stands weighted by its credit for the task type; lowest bid wins.  A task with no
    idle capable robot waits (later tasks may go first); credit is updated (7) as each
    contract completes.  Waves are released after the previous one is allocated or
    completed, per the instance.
    """
    dist, n = problem.dist, problem.n_robots
    credit = CreditTable(n, credit_params.initial, credit_params.xi, credit_params.beta)
    routes: list[list[int]] = [[] for _ in range(n)]
    position = list(range(n))
    free_at = np.zeros(n)
    running: list[tuple[float, int, int]] = []  # (finish time, robot, node)
    unassigned: list[int] = []
    snapshots, now = [], 0.0

    def finish_until(t: float) -> None:
        for item in sorted(x for x in running if x[0] <= t + 1e-12):
            running.remove(item)
            credit.record(item[1], problem.task_kind[problem.task_of(item[2])], True)

    for tasks in _waves(problem):
        if problem.waves_after == "completed" and running:
            now = max(now, max(x[0] for x in running))
        finish_until(now)
        waiting = [int(t) for t in _drop_incapable(problem, tasks, unassigned)]
        while waiting:
            idle = free_at <= now + 1e-12
            for t in list(waiting):
                eligible = np.flatnonzero(problem.capable[:, t] & idle)
                if eligible.size == 0:
                    continue
                node = problem.node(t)
                kind = problem.task_kind[t]
                bids = credit_bid(dist[np.array(position)[eligible], node],
                                  np.array([credit.of(int(r), kind) for r in eligible]),
                                  credit_params.alpha, credit_params.beta)
                r = int(eligible[np.argmin(bids)])
                travel = completion_time(dist[position[r], node], problem.speed[r], problem.service[t])
                free_at[r] = now + travel
                running.append((free_at[r], r, node))
                routes[r].append(node)
                position[r] = node
                idle[r] = False
                waiting.remove(t)
            if waiting:  # wait until the next robot becomes free
                now = float(min(x[0] for x in running))
                finish_until(now)
        snapshots.append([list(r) for r in routes])
    if running:
        finish_until(max(x[0] for x in running))
    return Allocation(routes, sorted(unassigned), credit, snapshots, problem.n_tasks)
