"""Offline planning: an instance and a method in, a plan (the stable format) out.

The methods:

* ``aga-cnp``: the improved auction (14)-(17) with the adaptive GA pricing each pooled
  task, then the improvement step (:mod:`tendernet.agent.planning.polish`); ``paper_only`` skips it;
* ``sga-cnp``: the same auction with the simple GA (fixed rates, no Metropolis), the
  paper's baseline, never polished;
* ``auction``: the traditional auction of Fig. 10a (append, no re-ordering);
* ``cnp``: the traditional contract net of section 3.1 (one task at a time, idle robots
  only, credit bids (6) and updates (7)).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np

from tendernet.agent.costs import travel_costs
from tendernet.agent.planning.allocate import (
    Allocation,
    allocate_contract_net,
    allocate_improved,
    allocate_traditional_auction,
)
from tendernet.agent.planning.auction import AuctionParams
from tendernet.agent.planning.capability import capability_matrix, capable
from tendernet.agent.planning.credit import CreditParams
from tendernet.agent.planning.ga import GAParams
from tendernet.agent.planning.jobs import job_dwell, job_route, job_seconds, loaded_factor, node_matrix
from tendernet.agent.planning.objective import check_objective
from tendernet.agent.planning.problem import Problem, problem_from_arrays
from tendernet.agent.planning.route import completion_time, route_cost
from tendernet.protocol.instance import Instance, Plan

Method = Literal["aga-cnp", "sga-cnp", "auction", "cnp"]
METHODS: tuple[str, ...] = ("aga-cnp", "sga-cnp", "auction", "cnp")


TopK = int | None | Literal["auto"]


@dataclass(frozen=True)
class PlanOptions:
    """How :func:`plan_instance` runs a method; every field is checked here, once.

    ``price_top_k``: how many of a bidder's cheapest insertions the GA re-prices (the
    others keep their insertion price, an upper bound); None = all of them; ``"auto"`` =
    the method's default: 8 with the improvement step (which repairs what pricing misses,
    at a fraction of the cost), all of them for the paper's procedure alone.

    ``objective``: what ``aga-cnp`` / ``sga-cnp`` minimise (:mod:`~tendernet.agent.planning.objective`);
    None = the instance's ``objective`` field, whose default is ``"makespan"``.  The
    baselines (``auction``, ``cnp``) have one rule each and ignore it.
    """

    def objective_for(self, inst: Instance) -> str:
        return self.objective if self.objective is not None else inst.objective

    paper_only: bool = False
    population: int | None = None  # None = Table 6's 100
    generations: int | None = None  # None = Table 6's 50
    price_top_k: TopK = "auto"
    auction: AuctionParams = field(default_factory=AuctionParams)
    objective: str | None = None  # "makespan" | "distance"; None = the instance's (default makespan)

    def __post_init__(self) -> None:
        if self.objective is not None:
            check_objective(self.objective)
        if self.population is not None and self.population < 2:
            raise ValueError(f"population < 2 not understood ({self.population}).")
        if self.generations is not None and self.generations < 0:
            raise ValueError(f"generations < 0 not understood ({self.generations}).")
        k = self.price_top_k
        if not (k is None or k == "auto" or (isinstance(k, int | np.integer) and not isinstance(k, bool) and k >= 1)):
            raise ValueError(f"price_top_k not an int >= 1, None or 'auto' not understood ({k!r}).")
        if not isinstance(self.auction, AuctionParams):
            raise ValueError(f"auction not an AuctionParams not understood ({self.auction!r}).")

    def top_k(self, polish: bool) -> int | None:
        """``price_top_k`` with ``"auto"`` resolved for a run with or without the polish."""
        if self.price_top_k == "auto":
            return 8 if polish else None
        return self.price_top_k


def problem_from_instance(inst: Instance) -> Problem:
    """The adapter from the instance format to planning's arrays (formula (4) evaluated here).

    With a ``layout`` the travel costs are the shortest paths around its obstacles
    (:func:`tendernet.agent.costs.travel_costs`, the same the bidders price with); else
    the instance's metric.  A task with ``stops`` is one node whose internal route
    (``at`` then its stops) is folded into the matrix and whose dwell is all of its
    stops' (:mod:`tendernet.agent.planning.jobs`), so the route cost (8) and the
    completion times count them; its service time also carries its internal route's extra
    time at the loaded speed (``jobs.job_seconds``).
    """
    b, q, _ = capability_matrix([r.capabilities for r in inst.robots], [t.requires for t in inst.tasks])
    starts = np.array([r.start for r in inst.robots], dtype=np.float64).reshape(-1, 2)
    points = np.array([t.at for t in inst.tasks], dtype=np.float64).reshape(-1, 2)
    routes = [starts[i : i + 1] for i in range(len(starts))] + [job_route(t.at, t.stops) for t in inst.tasks]
    dist, internal = node_matrix(travel_costs(inst.metric, inst.layout or None), routes)
    # inside a job the robot carries goods: its internal route at the loaded speed, carried in
    # the job's service time (planning/jobs.py); one factor per fleet (exact when the robots'
    # speeds agree, the mean otherwise: service is per job, not per robot and job)
    loaded = np.array([loaded_factor(r.speed, r.speed_loaded) for r in inst.robots])
    factor = float(loaded.mean()) if inst.robots else 0.0
    dwell = np.array([job_dwell(t.service_s, t.stops) for t in inst.tasks])
    problem = problem_from_arrays(
        starts,
        points,
        metric=inst.metric,
        dist=dist,
        speed=np.array([r.speed for r in inst.robots]),
        capable_mask=capable(b, q),
        wave=np.array([t.wave for t in inst.tasks], dtype=np.intp),
        service=job_seconds(dwell, internal[len(inst.robots):], factor),
        task_kind=[t.kind for t in inst.tasks],
        waves_after=inst.waves_after,
        robot_ids=[r.id for r in inst.robots],
        task_ids=[t.id for t in inst.tasks],
        internal=internal,
    )
    return replace(problem, loaded=loaded)


def ga_params(method: str, options: PlanOptions) -> GAParams:
    """Table 6 GA.  The paper's procedure seeds one nearest-neighbour order and the rest at
    random; the default aga-cnp also seeds the cheapest insertion (so pricing never loses
    to it) and one-move neighbours of both."""
    paper = method == "sga-cnp" or options.paper_only
    seeding = {"seed_incumbent": not paper, "neighbour_share": 0.0 if paper else 0.2}
    ga = GAParams.sga(**seeding) if method == "sga-cnp" else GAParams.aga(**seeding)
    if options.population is not None:
        ga = ga.with_population(options.population)
    if options.generations is not None:
        ga = replace(ga, generations=options.generations)
    return ga


def credit_params(inst: Instance) -> CreditParams:
    """The instance's ``credit`` section as the planner's parameter object."""
    c = inst.credit
    return CreditParams(alpha=c.alpha, beta=c.beta, xi=c.xi, initial=c.initial)


def allocate(problem: Problem, inst: Instance, method: str, seed: int,
             options: PlanOptions = PlanOptions()) -> Allocation:
    if method == "auction":
        return allocate_traditional_auction(problem)
    if method == "cnp":
        return allocate_contract_net(problem, credit_params(inst))
    if method not in ("aga-cnp", "sga-cnp"):
        raise ValueError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    # The SGA baseline is the paper's procedure; only aga-cnp adds the improvement step.
    polish = method == "aga-cnp" and not options.paper_only
    params = replace(options.auction, price_top_k=options.top_k(polish))
    return allocate_improved(problem, np.random.default_rng(seed), ga_params(method, options),
                             params, credit_params(inst), polish=polish, objective=options.objective_for(inst))


def route_lengths(problem: Problem, routes: list[list[int]]) -> np.ndarray:
    return np.array([route_cost(problem.dist, i, r) for i, r in enumerate(routes)])


def route_times(problem: Problem, routes: list[list[int]]) -> np.ndarray:
    """Completion time per robot: distance / speed plus the dwell of each task (as in (16)).

    The distance includes the jobs' internal routes and the dwell all of their stops'."""
    lengths = route_lengths(problem, routes)
    dwell = np.array([problem.service[[problem.task_of(n) for n in r]].sum() for r in routes])
    if problem.loaded is not None and problem.internal is not None and len(routes):
        # ``service`` carries the fleet's mean loaded surcharge; each robot's own is exact here
        inside = np.array([problem.internal[r].sum() if r else 0.0 for r in routes])
        dwell = dwell + inside * (problem.loaded - problem.loaded.mean())
    return completion_time(lengths, problem.speed, dwell)


def to_plan(problem: Problem, inst: Instance, routes: list[list[int]], unassigned: list[int],
            method: str, seed: int, wall_s: float, objective: str = "") -> Plan:
    """The plan format; totals are recomputed from the routes, never carried over."""
    lengths = route_lengths(problem, routes)
    times = route_times(problem, routes)
    return Plan(
        instance=inst.name,
        method=method,
        seed=seed,
        routes={rid: [problem.task_ids[problem.task_of(n)] for n in r]
                for rid, r in zip(problem.robot_ids, routes, strict=True)},
        unassigned=[problem.task_ids[t] for t in unassigned],
        total_distance=round(float(lengths.sum()), 6),
        makespan=round(float(lengths.max(initial=0.0)), 6),
        per_robot_distance={rid: round(float(v), 6) for rid, v in zip(problem.robot_ids, lengths, strict=True)},
        wall_s=round(wall_s, 4),
        makespan_s=round(float(times.max(initial=0.0)), 6),
        per_robot_time_s={rid: round(float(v), 6) for rid, v in zip(problem.robot_ids, times, strict=True)},
        objective=objective,
        distance_variance=round(float(np.var(lengths)), 6),
    )


def plan_instance(inst: Instance, method: str = "aga-cnp", seed: int = 0,
                  options: PlanOptions = PlanOptions()) -> tuple[Plan, Allocation, Problem]:
    """Plan an instance in-process; returns the plan, the raw allocation and the problem.

    Any instance the format accepts is planned (up to ``MAX_JOBS`` tasks); beyond about
    1000 tasks that takes minutes (docs/instance-format.md, "Limits").
    """
    t0 = time.perf_counter()
    problem = problem_from_instance(inst)
    alloc = allocate(problem, inst, method, seed, options)
    wall = time.perf_counter() - t0
    label = f"{method}+paper-only" if options.paper_only and method == "aga-cnp" else method
    objective = options.objective_for(inst) if method in ("aga-cnp", "sga-cnp") else ""
    return to_plan(problem, inst, alloc.routes, alloc.unassigned, label, seed, wall, objective), alloc, problem
