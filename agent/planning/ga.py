"""The adaptive genetic algorithm (AGA) that orders one robot's task list, section 3.2.2.

Batched: one call orders B independent lists of the same length L at once (a bidder
pricing every task of its task pool gives B candidate lists S + t_j, all of length
|S| + 1), so each generation is a handful of numpy operations on (B, P, L) arrays.

Per list the GA follows the paper:

* encoding: a permutation of the list's tasks; the start (the robot, or the task it is
  executing, which stays first) is fixed and not part of the chromosome;
* initial population (step 1): neighbourhood-search seeds (the list as given, which the
  caller passes as the cheapest insertion of the new task, the nearest-neighbour tour,
  and one-move neighbours of both) plus random permutations;
* fitness (10): f = 1 / (D(i, S + t_j) - D(i, S) + eps);
* selection (11): roulette wheel, plus elitism (Table 6: 50 elites of 100);
* adaptive crossover / mutation (12) on the fitter parent's fitness (AGA), fixed rates
  for the simple GA (SGA) baseline; order crossover (OX) and inversion / insertion
  mutation, which keep every chromosome a permutation;
* Metropolis acceptance (13) of each child against the old population's best (AGA only);
* stop (step 6): ``generations`` reached, or the best unchanged ``stagnation`` generations
  (:meth:`GAParams.stop`); any other :class:`~tendernet.agent.planning.stop.StopCriterion`,
  e.g. a bidder's :class:`~tendernet.agent.planning.stop.Deadline`, can be passed instead.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Literal

import numpy as np

from tendernet.agent.planning.stop import FirstOf, MaxGenerations, Stagnation, StopCriterion


@dataclass(frozen=True)
class GAParams:
    """GA parameters; defaults are the paper's Table 6 (population 100, 50 generations, 50 elites).

    ``k1..k3`` shape the crossover rate and ``k4..k6`` the mutation rate of formula (12):
    k*sin(x) between f_min and f_max, the second constant at f_min, the third at f_max
    (fit individuals are disturbed less).  The paper does not print k1..k6.  These were
    chosen on random 12-task lists against near-optimal orders (see docs/paper.md): lower
    mutation constants (e.g. k4..k6 = 0.5, 0.5, 0.05) made the AGA *worse* than the SGA,
    because the fitness (10) is so skewed that all but the best few sit near x = 1 and
    the best few, the ones most worth mutating, barely were.
    """

    population: int = 100
    generations: int = 50
    elite: int = 50
    stagnation: int = 10
    adaptive: bool = True  # formula (12); False = fixed rates (SGA)
    metropolis: bool = True  # formula (13); False for SGA
    k1: float = 0.9
    k2: float = 0.9
    k3: float = 0.6
    k4: float = 1.0
    k5: float = 1.0
    k6: float = 0.8
    sine: Literal["printed", "half-pi"] = "printed"  # sin(x) as printed, or sin(pi/2 * x)
    crossover_rate: float = 0.9  # fixed P_c of the SGA
    mutation_rate: float = 0.5  # fixed P_m of the SGA (Table 6)
    temperature: float = 0.05  # Metropolis k of (13), on the relative cost gap to the best
    cooling: float = 0.95  # temperature multiplier per generation
    eps: float = 1e-3  # epsilon of (10), relative to the mean edge length
    seed_incumbent: bool = True  # also seed the list as given (the cheapest insertion)
    neighbour_share: float = 0.2  # share of the population seeded by one-move neighbours of the seeds

    def __post_init__(self) -> None:
        if self.population < 2:
            raise ValueError(f"population < 2 not understood ({self.population}).")
        if not 0 <= self.elite < self.population:
            raise ValueError(f"elite outside [0, population = {self.population}) not understood ({self.elite}).")
        if self.generations < 0:
            raise ValueError(f"generations < 0 not understood ({self.generations}).")
        if self.stagnation < 1:
            raise ValueError(f"stagnation < 1 not understood ({self.stagnation}).")
        for name in ("k1", "k2", "k3", "k4", "k5", "k6", "crossover_rate", "mutation_rate", "neighbour_share"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} outside [0, 1] not understood ({getattr(self, name)}).")
        if self.temperature <= 0:
            raise ValueError(f"temperature <= 0 not understood ({self.temperature}).")
        if not 0 < self.cooling <= 1:
            raise ValueError(f"cooling outside (0, 1] not understood ({self.cooling}).")

    def stop(self) -> StopCriterion:
        """Step 6's stop: ``generations`` reached, or every list stagnant ``stagnation`` generations."""
        return FirstOf(MaxGenerations(self.generations), Stagnation(self.stagnation))

    @classmethod
    def aga(cls, **kw: object) -> GAParams:
        return cls(**kw)  # type: ignore[arg-type]

    @classmethod
    def sga(cls, **kw: object) -> GAParams:
        """The simple GA baseline: same operators, fixed P_c / P_m, no Metropolis step."""
        return cls(adaptive=False, metropolis=False, **kw)  # type: ignore[arg-type]

    def with_population(self, population: int) -> GAParams:
        """Same GA at another population size, keeping Table 6's elite share (half)."""
        return replace(self, population=population, elite=max(1, population // 2))


def _local_distances(dist: np.ndarray, starts: np.ndarray, genes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Start->gene (B, L) and gene->gene (B, L, L) distances for each batch row."""
    sd = dist[starts[:, None], genes]
    ld = dist[genes[:, :, None], genes[:, None, :]]
    return sd, ld


def _costs(sd: np.ndarray, ld: np.ndarray, pop: np.ndarray) -> np.ndarray:
    """Route cost (8) of every chromosome: pop (B, P, L) of local gene ids -> (B, P)."""
    b = np.arange(pop.shape[0])[:, None]
    cost = sd[b, pop[..., 0]]
    if pop.shape[-1] > 1:
        cost = cost + ld[b[..., None], pop[..., :-1], pop[..., 1:]].sum(axis=-1)
    return cost


def _nearest_neighbour(sd: np.ndarray, ld: np.ndarray) -> np.ndarray:
    """Nearest-neighbour tour from the start, per batch row: (B, L) local ids."""
    bsz, n = sd.shape
    rows = np.arange(bsz)
    visited = np.zeros((bsz, n), dtype=bool)
    order = np.empty((bsz, n), dtype=np.intp)
    cur = sd
    for step in range(n):
        nxt = np.argmin(np.where(visited, np.inf, cur), axis=1)
        order[:, step] = nxt
        visited[rows, nxt] = True
        cur = ld[rows, nxt]
    return order


def _cut_points(rng: np.random.Generator, n_rows: int, length: int) -> tuple[np.ndarray, np.ndarray]:
    a = rng.integers(0, length, n_rows)
    b = rng.integers(0, length, n_rows)
    return np.minimum(a, b)[:, None], np.maximum(a, b)[:, None] + 1  # segment [i, j), len >= 1


def _stable_partition(keep: np.ndarray) -> np.ndarray:
    """Target index per element that moves the True entries of each row first, order kept."""
    first = np.cumsum(keep, axis=1) - 1
    rest = keep.sum(axis=1, keepdims=True) + np.cumsum(~keep, axis=1) - 1
    return np.where(keep, first, rest)


def order_crossover(a: np.ndarray, b: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """OX on rows of permutations (N, L): a's segment stays in place, b fills the rest in order."""
    n_rows, length = a.shape
    pos = np.arange(length)[None, :]
    i, j = _cut_points(rng, n_rows, length)
    seg = (pos >= i) & (pos < j)
    gene_in_seg = np.zeros_like(seg)
    np.put_along_axis(gene_in_seg, a, seg, axis=1)
    keep_b = ~np.take_along_axis(gene_in_seg, b, axis=1)
    b_sorted = np.empty_like(b)
    np.put_along_axis(b_sorted, _stable_partition(keep_b), b, axis=1)
    # Positions outside the segment in order, then the segment's own (closed form of a
    # stable partition, since the segment [i, j) is contiguous).
    seg_len = j - i
    n_free = length - seg_len
    free_pos = np.where(pos < i, pos, np.where(pos < n_free, pos + seg_len, i + pos - n_free))
    vals = np.where(pos < n_free, b_sorted, np.take_along_axis(a, free_pos, axis=1))
    child = a.copy()
    np.put_along_axis(child, free_pos, vals, axis=1)
    return child


def invert_segment(a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Inversion mutation: reverse a random segment of each row (a 2-opt move on the path)."""
    n_rows, length = a.shape
    pos = np.arange(length)[None, :]
    i, j = _cut_points(rng, n_rows, length)
    idx = np.where((pos >= i) & (pos < j), i + j - 1 - pos, pos)
    return np.take_along_axis(a, idx, axis=1)


def move_gene(a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Insertion mutation: take one gene out and put it back elsewhere (an or-opt move)."""
    n_rows, length = a.shape
    pos = np.arange(length)[None, :]
    src = rng.integers(0, length, (n_rows, 1))
    dst = rng.integers(0, length, (n_rows, 1))
    lo, hi = np.minimum(src, dst), np.maximum(src, dst)
    inside = (pos >= lo) & (pos <= hi)
    shift = np.where(src < dst, 1, -1)  # close the gap towards src, open one at dst
    idx = np.where(inside, pos + shift, pos)
    idx = np.where(pos == dst, src, idx)
    return np.take_along_axis(a, idx, axis=1)


def mutate(a: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """Half the rows get an inversion, half an insertion move."""
    out = a.copy()
    inv = rng.random((a.shape[0],)) < 0.5  # a shape (not a bare size): numpy's stubs then type it an array
    if inv.any():
        out[inv] = invert_segment(a[inv], rng)
    if (~inv).any():
        out[~inv] = move_gene(a[~inv], rng)
    return out


def _roulette(fit: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    """Formula (11): k draws per row with P(i) = f(i) / sum f; returns (B, k) indices."""
    bsz, p = fit.shape
    cum = np.cumsum(fit, axis=1)
    cum = cum / cum[:, -1:]
    offs = np.arange(bsz)[:, None]
    flat = (cum + offs).ravel()
    draws = rng.random((bsz, k)) + offs
    idx = np.searchsorted(flat, draws.ravel(), side="right").reshape(bsz, k) - offs * p
    return np.clip(idx, 0, p - 1)


def _fitness(cost: np.ndarray, base: np.ndarray, eps: np.ndarray) -> np.ndarray:
    """Formula (10): 1 / (extra distance + eps).

    A re-ordering can make S + t_j shorter than the incumbent D(i, S), so the extra is
    clipped at 0 from below; ``eps`` (relative to the instance's scale) bounds the
    fitness of a zero-extra chromosome.
    """
    return 1.0 / (np.maximum(cost - base[:, None], 0.0) + eps[:, None])


def _adaptive_rate(f: np.ndarray, fmin: np.ndarray, fmax: np.ndarray, k_mid: float, k_min: float,
                   k_max: float, sine: str) -> np.ndarray:
    """Formula (12): k_mid * sin(x), x = (f_max - f) / (f_max - f_min); k_min at f_min, k_max at f_max."""
    span = fmax - fmin
    x = np.where(span > 0, (fmax - f) / np.where(span > 0, span, 1.0), 0.0)
    if sine == "half-pi":
        x = x * (math.pi / 2)
    rate = k_mid * np.sin(x)
    rate = np.where(f <= fmin, k_min, rate)
    return np.where(f >= fmax, k_max, rate)


@dataclass(frozen=True)
class GAResult:
    orders: np.ndarray  # (B, L) node ids, best order per row
    costs: np.ndarray  # (B,) route cost (8) of that order from its start
    generations: int
    history: np.ndarray  # (generations + 1, B) best cost per generation


def order_tasks(
    dist: np.ndarray,
    starts: np.ndarray,
    genes: np.ndarray,
    rng: np.random.Generator,
    params: GAParams = GAParams(),
    base_costs: np.ndarray | None = None,
    stop: StopCriterion | None = None,
) -> GAResult:
    """Order B task lists with the (adaptive) GA; pure: arrays and a seeded generator in.

    ``starts`` (B,): start node per list.  ``genes`` (B, L): the task nodes of each list,
    in the incumbent order (seeded into the population).  ``base_costs`` (B,): D(i, S) of
    formula (10), the cost before the new task (0 when ordering a list from scratch).
    ``stop`` is asked before each generation; None = ``params.stop()`` (step 6).  A run cut
    short (a deadline) returns the best order found so far; elitism keeps it.
    """
    starts = np.asarray(starts, dtype=np.intp)
    genes = np.asarray(genes, dtype=np.intp)
    bsz, length = genes.shape
    sd, ld = _local_distances(dist, starts, genes)
    if length <= 1 or bsz == 0:
        costs = sd[:, 0] if length == 1 else np.zeros(bsz)
        return GAResult(genes.copy(), costs, 0, costs[None, :])
    base = np.zeros(bsz) if base_costs is None else np.asarray(base_costs, dtype=np.float64)
    eps = params.eps * np.maximum(ld.mean(axis=(1, 2)), 1e-12)
    p = params.population
    rows = np.arange(bsz)[:, None]

    # Step 1: neighbourhood seeds + random permutations.
    nn = _nearest_neighbour(sd, ld)[:, None, :]
    if params.seed_incumbent:
        incumbent = np.broadcast_to(np.arange(length), (bsz, 1, length))
        seeds = np.concatenate([incumbent, nn], axis=1)
    else:
        seeds = nn
    pop = np.argsort(rng.random((bsz, p, length)), axis=2)
    n_seed = min(p, max(seeds.shape[1], int(p * params.neighbour_share)))
    if n_seed > seeds.shape[1]:  # one-move neighbours of the seeds
        extra = n_seed - seeds.shape[1]
        around = np.repeat(seeds, -(-extra // seeds.shape[1]), axis=1)[:, :extra]
        around = mutate(around.reshape(-1, length), rng).reshape(bsz, extra, length)
        seeds = np.concatenate([seeds, around], axis=1)
    pop[:, : seeds.shape[1]] = seeds[:, :p]
    cost = _costs(sd, ld, pop)

    n_child = p - params.elite
    history = [cost.min(axis=1)]
    stagnant = np.zeros(bsz, dtype=np.intp)
    temperature = params.temperature
    stop = params.stop() if stop is None else stop
    gen = 0
    while not stop(gen, stagnant):
        gen += 1
        order = np.argsort(cost, axis=1, kind="stable")
        pop = pop[rows, order]
        cost = cost[rows, order]
        fit = _fitness(cost, base, eps)
        fmax, fmin = fit[:, :1], fit[:, -1:]

        pa = _roulette(fit, n_child, rng)
        pb = _roulette(fit, n_child, rng)
        par_a, par_b = pop[rows, pa], pop[rows, pb]
        f_par = np.maximum(fit[rows, pa], fit[rows, pb])
        if params.adaptive:
            pc = _adaptive_rate(f_par, fmin, fmax, params.k1, params.k2, params.k3, params.sine)
            pm = _adaptive_rate(f_par, fmin, fmax, params.k4, params.k5, params.k6, params.sine)
        else:
            pc = np.full(f_par.shape, params.crossover_rate)
            pm = np.full(f_par.shape, params.mutation_rate)

        # Operators run only on the rows their rate selects.
        child = par_a.reshape(-1, length).copy()
        cross = rng.random(child.shape[0]) < pc.ravel()
        if cross.any():
            child[cross] = order_crossover(child[cross], par_b.reshape(-1, length)[cross], rng)
        mut = rng.random(child.shape[0]) < pm.ravel()
        if mut.any():
            child[mut] = mutate(child[mut], rng)
        child = child.reshape(bsz, n_child, length)
        child_cost = _costs(sd, ld, child)

        if params.metropolis:
            # (13): each child is compared with the individual of the previous generation
            # in its slot; a fitter child is kept, a less fit one with probability
            # exp(delta_f / k), delta_f its gap to the old best.  Because f of (10) is a
            # reciprocal, the gap is taken on the route cost it is monotone in (relative,
            # <= 0), which keeps k meaningful across instance scales.  A rejected child
            # leaves the old individual in place, so diversity is not lost to clones.
            old = pop[:, params.elite :]
            old_cost = cost[:, params.elite :]
            delta = (cost[:, :1] - child_cost) / np.maximum(cost[:, :1], 1e-12)
            accept = (child_cost <= old_cost) | (rng.random(delta.shape) < np.exp(delta / temperature))
            child = np.where(accept[..., None], child, old)
            child_cost = np.where(accept, child_cost, old_cost)
            temperature *= params.cooling

        pop = np.concatenate([pop[:, : params.elite], child], axis=1)
        cost = np.concatenate([cost[:, : params.elite], child_cost], axis=1)
        best = cost.min(axis=1)
        stagnant = np.where(best < history[-1] - 1e-12, 0, stagnant + 1)
        history.append(best)

    best_idx = np.argmin(cost, axis=1)
    best_local = pop[np.arange(bsz), best_idx]
    orders = np.take_along_axis(genes, best_local, axis=1)
    return GAResult(orders, cost[np.arange(bsz), best_idx], gen, np.array(history))
