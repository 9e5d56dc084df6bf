"""The improvement step that follows the auction (not in the paper; ``--paper-only`` skips it).

The auction awards one task at a time and cannot undo early choices.  This step stays
within what the protocol lets robots do with the contracts they hold:

* a robot polishes its own list: 2-opt (reverse a stretch) and or-opt (move 1-3
  consecutive tasks), its executing task staying first;
* two robots exchange contracts: relocate a stretch of 1-3 tasks to the other robot,
  swap two tasks, or swap the tails of their lists (2-opt*), each only where the receiving
  robot is capable (4);
* re-tendering: a cluster of contracts is handed back to the pool and re-awarded by
  cheapest insertion, kept only if the fleet's total distance (9) falls.

Moves are evaluated vectorised over granular neighbourhoods (each task's nearest
nodes), best improvement first.

Costs may be asymmetric: a job with stops enters at its start and leaves from its end,
its internal route folded into the arcs that enter it (:mod:`~tendernet.agent.planning.jobs`),
so D[a, b] != D[b, a].  Every move's delta is a sum of arcs it adds and removes, which
stays exact, except for the moves that reverse a stretch of jobs (2-opt, a relocated
stretch put back reversed): the stretch is then driven the other way, and its own arcs
change too.  With an asymmetric matrix those deltas add the stretch's backward minus
forward cost (prefix sums along each route, :func:`_prefixes`); with a symmetric one
that term is zero and is not computed, so point-task plans are the same as before.

The objective is the caller's (:mod:`~tendernet.agent.planning.objective`):

* ``"distance"``: the total distance (9), as before the objective existed (same moves,
  same random draws, the same plans);
* ``"makespan"``: the latest completion time (travel at each robot's speed plus the
  service time of its tasks plus what it has committed to), ties broken by the total
  distance.  A move is taken if it lowers the makespan, or leaves it unchanged and
  shortens the total; so a move out of the critical (longest) route is taken even when
  the total grows.  Besides the granular neighbourhoods, every task of the critical route
  may be relocated anywhere in the fleet or swapped with any task, and re-tendering
  often releases the critical route's tasks; released tasks are re-inserted where they
  raise the running makespan least, then as cheaply as possible.  Nothing ever raises
  the makespan: a trial plan is kept only if its (makespan, total) key is better.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from tendernet.agent.planning.jobs import is_symmetric
from tendernet.agent.planning.objective import TIE, better, check_objective, plan_key, route_times
from tendernet.agent.planning.route import route_cost

_K_NEIGHBOURS = 24
_IMPROVE = 1e-9


class _Routes:
    """Linked view of the lists: predecessor, successor, route and position per node."""

    def __init__(self, anchors: list[int], routes: list[list[int]], size: int) -> None:
        self.end = size  # virtual end node: distance 0 from everything
        self.succ = np.full(size + 1, size, dtype=np.intp)
        self.pred = np.full(size + 1, -1, dtype=np.intp)
        self.rid = np.full(size + 1, -1, dtype=np.intp)
        self.pos = np.full(size + 1, -2, dtype=np.intp)
        for r, (a, route) in enumerate(zip(anchors, routes, strict=True)):
            chain = [a, *route]
            arr = np.array(chain, dtype=np.intp)
            self.rid[arr] = r
            self.pos[arr] = np.arange(-1, len(route))
            self.succ[arr[:-1]] = arr[1:]
            self.pred[arr[1:]] = arr[:-1]


def _prefixes(d: np.ndarray, anchors: list[int], routes: list[list[int]], size: int) -> tuple[np.ndarray, np.ndarray]:
    """Per node: cost from its route's anchor to it driven forwards, and the same arcs driven backwards.

    The cost of the stretch a..b (a before b in one route) is ``fwd[b] - fwd[a]``; reversed,
    ``bwd[b] - bwd[a]``.  Only needed for asymmetric costs.
    """
    fwd = np.zeros(size + 1)
    bwd = np.zeros(size + 1)
    for a, route in zip(anchors, routes, strict=True):
        if not route:
            continue
        chain = np.array([a, *route], dtype=np.intp)
        fwd[chain[1:]] = np.cumsum(d[chain[:-1], chain[1:]])
        bwd[chain[1:]] = np.cumsum(d[chain[1:], chain[:-1]])
    return fwd, bwd


def _reversal(pre: tuple[np.ndarray, np.ndarray] | None, a: np.ndarray, b: np.ndarray) -> np.ndarray | float:
    """Extra cost of driving the stretch a..b (a first) backwards: 0 for symmetric costs (``pre`` None)."""
    if pre is None:
        return 0.0
    fwd, bwd = pre
    return (bwd[b] - bwd[a]) - (fwd[b] - fwd[a])


def _two_opt_delta(d: np.ndarray, st: _Routes, q: np.ndarray, y: np.ndarray,
                   pre: tuple[np.ndarray, np.ndarray] | None) -> np.ndarray:
    """Change of route cost (8) when the stretch between q and y of one route is reversed.

    Symmetric costs: the classic two arcs out, two in.  Asymmetric: the move is the same
    (the stretch after the earlier of the two up to the later is reversed, ``_apply``),
    but which arcs it adds depends on which comes first, and the reversed stretch costs
    what it costs backwards.
    """
    succ = st.succ
    if pre is None:
        return d[q, y] + d[succ[q], succ[y]] - d[q, succ[q]] - d[y, succ[y]]
    first = st.pos[q] < st.pos[y]
    lo, hi = np.where(first, q, y), np.where(first, y, q)
    slo, shi = succ[lo], succ[hi]
    return d[lo, hi] + d[slo, shi] - d[lo, slo] - d[hi, shi] + _reversal(pre, slo, hi)


def _proximity(d: np.ndarray, play: np.ndarray, internal: np.ndarray | None, asym: bool) -> np.ndarray:
    """Closeness between the nodes that moves start from (a copy: the caller masks it).

    Symmetric: the matrix itself.  Asymmetric: the travel between two jobs in either
    direction, their internal routes left out (they are paid wherever a job goes).
    """
    sub = d[np.ix_(play, play)].copy()
    if not asym:
        return sub
    if internal is not None:
        sub -= np.append(internal, 0.0)[play][None, :]
    return np.minimum(sub, sub.T)


def _extended(dist: np.ndarray) -> np.ndarray:
    n = dist.shape[0]
    ext = np.zeros((n + 1, n + 1))
    ext[:n, :n] = dist
    return ext


def _tail_capable(cap_n: np.ndarray, routes: list[list[int]], size: int) -> np.ndarray:
    """tail[node, r]: robot r is capable of every task from ``node`` to the end of its list."""
    n = cap_n.shape[0]
    tail = np.ones((size + 1, n), dtype=bool)
    for route in routes:
        if route:
            arr = np.array(route, dtype=np.intp)
            tail[arr] = np.logical_and.accumulate(cap_n[:, arr[::-1]].T, axis=0)[::-1]
    return tail


def _best_move(d: np.ndarray, st: _Routes, tasks: np.ndarray, play: np.ndarray, nb: np.ndarray,
               cap_n: np.ndarray, tail: np.ndarray,
               pre: tuple[np.ndarray, np.ndarray] | None = None) -> tuple[Any, ...] | None:
    """Best improving move over all neighbourhoods, or None at a local optimum.

    ``pre``: the routes' prefix costs (:func:`_prefixes`) for asymmetric costs, else None."""
    end = st.end
    succ, pred, rid = st.succ, st.pred, st.rid
    best: tuple[float, tuple[Any, ...] | None] = (-_IMPROVE, None)  # (delta, move for _apply)
    n_anchor = play.size - tasks.size
    nb_t = nb[n_anchor:]  # neighbours of the task rows
    u = tasks[:, None]

    # Relocate a stretch of k = 1..3 tasks (or-opt within a list, or to another robot).
    cand = np.concatenate([nb_t, pred[nb_t]], axis=1)
    valid_v = (cand >= 0) & (cand != end)
    cand_safe = np.where(valid_v, cand, 0)
    sv = succ[cand_safe]
    rv = rid[cand_safe]
    p = pred[u]
    seg_ok = np.ones_like(u, dtype=bool)
    w = u
    in_seg = cand_safe == u
    cap_ok = cap_n[rv, u]
    for k in (1, 2, 3):
        if k > 1:
            w = succ[w]
            seg_ok = seg_ok & (w != end)
            w = np.where(seg_ok, w, u)
            in_seg = in_seg | (cand_safe == w)
            cap_ok = cap_ok & cap_n[rv, w]
        s = succ[w]
        rem = d[p, u] + d[w, s] - d[p, s]
        ins_f = d[cand_safe, u] + d[w, sv] - d[cand_safe, sv]
        ins_r = d[cand_safe, w] + d[u, sv] - d[cand_safe, sv] + _reversal(pre, u, w)
        ok = valid_v & seg_ok & ~in_seg & (cand_safe != p) & cap_ok
        for rev, ins in ((False, ins_f), (True, ins_r)):
            delta = np.where(ok, ins - rem, np.inf)
            i = np.unravel_index(np.argmin(delta), delta.shape)
            if delta[i] < best[0]:
                best = (delta[i], ("relocate", int(tasks[i[0]]), k, int(cand_safe[i]), rev))

    # Swap two tasks (within a list or between robots).
    x = nb_t
    is_task = (rid[x] >= 0) & (st.pos[x] >= 0)
    xs = np.where(is_task, x, 0)
    su, pu, sx, px = succ[u], pred[u], succ[xs], pred[xs]
    ok = is_task & (xs != u) & (su != xs) & (sx != u) & cap_n[rid[xs], u] & cap_n[rid[u], xs]
    delta = (d[pu, xs] + d[xs, su] - d[pu, u] - d[u, su]
             + d[px, u] + d[u, sx] - d[px, xs] - d[xs, sx])
    delta = np.where(ok, delta, np.inf)
    i = np.unravel_index(np.argmin(delta), delta.shape)
    if delta[i] < best[0]:
        best = (delta[i], ("swap", int(tasks[i[0]]), int(xs[i])))

    # 2-opt inside a list: new edge (q, y), reverse the stretch between them.
    q = play[:, None]
    y = nb
    sq, sy = succ[q], succ[y]
    same = (rid[y] == rid[q]) & (y != q) & (y != sq) & (y != pred[q])
    delta = np.where(same, d[q, y] + d[sq, sy] - d[q, sq] - d[y, sy] if pre is None
                     else _two_opt_delta(d, st, q, y, pre), np.inf)
    i = np.unravel_index(np.argmin(delta), delta.shape)
    if delta[i] < best[0]:
        best = (delta[i], ("two_opt", int(play[i[0]]), int(y[i])))

    # 2-opt* between two lists: q keeps its head and takes the tail from y on.
    x_is_task = st.pos[y] >= 0
    xs = np.where(x_is_task, y, 0)
    py = pred[xs]
    other = x_is_task & (rid[xs] != rid[q]) & (rid[xs] >= 0)
    cap_ok = tail[xs, np.maximum(rid[q], 0)] & tail[sq, np.maximum(rid[xs], 0)]
    delta = d[q, xs] + d[py, sq] - d[q, sq] - d[py, xs]
    delta = np.where(other & cap_ok, delta, np.inf)
    i = np.unravel_index(np.argmin(delta), delta.shape)
    if delta[i] < best[0]:
        best = (delta[i], ("two_opt_star", int(play[i[0]]), int(xs[i])))
    return best[1]


def _apply(move: tuple[Any, ...], st: _Routes, routes: list[list[int]]) -> None:
    kind = move[0]
    if kind == "relocate":
        _, u, k, v, rev = move
        ru, pu = st.rid[u], st.pos[u]
        seg = routes[ru][pu : pu + k]
        del routes[ru][pu : pu + k]
        if rev:
            seg = seg[::-1]
        rv = st.rid[v]
        at = 0 if st.pos[v] < 0 else routes[rv].index(v) + 1
        routes[rv][at:at] = seg
    elif kind == "swap":
        _, u, x = move
        ru, pu, rx, px = st.rid[u], st.pos[u], st.rid[x], st.pos[x]
        routes[ru][pu], routes[rx][px] = x, u
    elif kind == "two_opt":
        _, q, y = move
        r = st.rid[q]
        a, b = sorted((st.pos[q], st.pos[y]))
        routes[r][a + 1 : b + 1] = routes[r][a + 1 : b + 1][::-1]
    else:  # two_opt_star
        _, q, x = move
        rq, rx = st.rid[q], st.rid[x]
        cut_q, cut_x = st.pos[q] + 1, st.pos[x]
        tail_q, tail_x = routes[rq][cut_q:], routes[rx][cut_x:]
        routes[rq] = routes[rq][:cut_q] + tail_x
        routes[rx] = routes[rx][:cut_x] + tail_q


def local_search(d: np.ndarray, anchors: list[int], routes: list[list[int]], cap_n: np.ndarray,
                 max_moves: int = 100_000, *, asym: bool = False,
                 internal: np.ndarray | None = None) -> list[list[int]]:
    """Best-improvement descent to a local optimum of the total distance; ``d`` is extended.

    ``asym``: ``d`` is not symmetric (jobs with stops): reversals are priced as driven."""
    routes = [list(r) for r in routes]
    tasks = np.array(sorted(t for r in routes for t in r), dtype=np.intp)
    if tasks.size == 0:
        return routes
    size = d.shape[0] - 1
    play = np.concatenate([np.array(anchors, dtype=np.intp), tasks])
    k = min(_K_NEIGHBOURS, play.size - 1)
    sub = _proximity(d, play, internal, asym)
    np.fill_diagonal(sub, np.inf)
    sub[:, : len(anchors)] = np.inf  # nothing is inserted before an anchor
    nb = play[np.argsort(sub, axis=1)[:, :k]] if k > 0 else np.zeros((play.size, 0), np.intp)
    for _ in range(max_moves):
        st = _Routes(anchors, routes, size)
        pre = _prefixes(d, anchors, routes, size) if asym else None
        move = _best_move(d, st, tasks, play, nb, cap_n, _tail_capable(cap_n, routes, size), pre)
        if move is None:
            break
        _apply(move, st, routes)
    return routes


def _total(d: np.ndarray, anchors: list[int], routes: list[list[int]]) -> float:
    return sum(route_cost(d, a, r) for a, r in zip(anchors, routes, strict=True))


def _retender(d: np.ndarray, anchors: list[int], routes: list[list[int]], cap_n: np.ndarray,
              rng: np.random.Generator, size: int) -> list[list[int]]:
    """Hand a cluster of contracts back to the pool and re-award each by cheapest insertion."""
    tasks = [t for r in routes for t in r]
    mode = rng.random()
    if mode < 0.2 and sum(1 for r in routes if r) > 1:
        # a whole robot's list: lets the fleet re-split the work between robots
        busy = [k for k, r in enumerate(routes) if r]
        released = list(routes[int(busy[rng.integers(len(busy))])])
    elif mode < 0.35:
        # a scattered handful, from anywhere
        n_out = min(len(tasks) - 1, int(rng.integers(2, max(3, len(tasks) // 5) + 1)))
        released = [tasks[i] for i in rng.choice(len(tasks), n_out, replace=False)]
    else:
        # a cluster around a seed task: small most of the time, now and then a third
        cap = len(tasks) // 3 if rng.random() < 0.3 else len(tasks) // 6
        n_out = min(len(tasks) - 1, int(rng.integers(2, max(3, cap) + 1)))
        seed = tasks[int(rng.integers(len(tasks)))]
        order = np.argsort(d[seed, np.array(tasks)])
        released = [tasks[i] for i in order[:n_out]]
    out = set(released)
    routes = [[t for t in r if t not in out] for r in routes]
    for t in rng.permutation(released):
        best = (np.inf, 0, 0)
        for r, (a, route) in enumerate(zip(anchors, routes, strict=True)):
            if not cap_n[r, t]:
                continue
            prev = np.array([a, *route], dtype=np.intp)
            nxt = np.array([*route, size], dtype=np.intp)
            delta = d[prev, t] + d[t, nxt] - d[prev, nxt]
            p = int(np.argmin(delta))
            if delta[p] < best[0]:
                best = (delta[p], r, p)
        routes[best[1]].insert(best[2], int(t))
    return routes


def polish_routes(
    dist: np.ndarray,
    anchors: list[int],
    pending: list[np.ndarray],
    capable_tasks: np.ndarray,
    n_robots: int,
    rng: np.random.Generator,
    retender_rounds: int | None = None,
    *,
    objective: str = "distance",
    speed: np.ndarray | None = None,
    service: np.ndarray | None = None,
    offset: np.ndarray | None = None,
    internal: np.ndarray | None = None,
    stop: Callable[[], bool] | None = None,
) -> list[list[int]]:
    """Improve the pending lists (after each anchor) for ``objective``; returns new lists.

    ``dist`` may be asymmetric (jobs with stops, :mod:`~tendernet.agent.planning.jobs`);
    ``internal`` (N,), the internal lengths folded into it, only sharpens the
    neighbourhoods then (None: taken as 0).

    ``capable_tasks`` is the (n, m) mask of (4); task node = n_robots + task index.
    ``retender_rounds`` defaults to a budget that grows with the number of tasks (for the
    makespan at least 16000 / tasks, at most 1000, but beyond the distance's budget only
    while re-tenders keep finding better plans).
    For ``"makespan"``: ``speed`` (n,) per robot (default 1), ``service`` (m,) dwell per
    task (default 0) and ``offset`` (n,) time each robot has already committed to before
    its anchor's list starts (default 0: e.g. the executing task's leg and dwell).
    ``stop`` (e.g. a wall-clock budget): asked before each re-tender; once it holds, the
    best plan found so far is returned.
    """
    objective = check_objective(objective)
    size = dist.shape[0]
    asym = not is_symmetric(dist)
    d = _extended(dist)
    cap_n = np.zeros((capable_tasks.shape[0], size + 1), dtype=bool)
    cap_n[:, n_robots:size] = capable_tasks
    routes = [[int(t) for t in p] for p in pending]
    n_tasks = sum(len(r) for r in routes)
    rounds = retender_rounds if retender_rounds is not None else int(min(400, 40 + 2 * n_tasks))
    if objective == "makespan":
        patience = max(rounds, 300)
        if retender_rounds is None:  # min-max plateaus need more re-tenders; small lists are cheap
            rounds = max(rounds, min(1000, 16_000 // max(n_tasks, 1)))
        n = len(anchors)
        fleet = _Fleet(
            speed=np.ones(n) if speed is None else np.asarray(speed, dtype=np.float64),
            svc=_node_service(service, n_robots, size),
            offset=np.zeros(n) if offset is None else np.asarray(offset, dtype=np.float64))
        return _polish_makespan(d, anchors, routes, cap_n, rng, rounds, fleet, patience, asym, internal, stop)
    routes = local_search(d, anchors, routes, cap_n, asym=asym, internal=internal)
    if n_tasks < 3:
        return routes
    best, best_cost = routes, _total(d, anchors, routes)
    for _ in range(rounds):
        if stop is not None and stop():
            break
        trial = local_search(d, anchors, _retender(d, anchors, best, cap_n, rng, size), cap_n,
                             asym=asym, internal=internal)
        cost = _total(d, anchors, trial)
        if cost < best_cost - _IMPROVE:
            best, best_cost = trial, cost
    return best


# --- the makespan objective -------------------------------------------------------------


@dataclass(frozen=True)
class _Fleet:
    """What completion times need besides distances: per robot and per node (extended)."""

    speed: np.ndarray  # (n,)
    svc: np.ndarray  # (size + 1,) service time per node; 0 for start nodes and the virtual end
    offset: np.ndarray  # (n,) time committed before the anchor's list


def _node_service(service: np.ndarray | None, n_robots: int, size: int) -> np.ndarray:
    svc = np.zeros(size + 1)
    if service is not None:
        svc[n_robots:size] = np.asarray(service, dtype=np.float64)
    return svc


def _lengths(d: np.ndarray, anchors: list[int], routes: list[list[int]]) -> np.ndarray:
    return np.array([route_cost(d, a, r) for a, r in zip(anchors, routes, strict=True)])


def _times(d: np.ndarray, anchors: list[int], routes: list[list[int]], fleet: _Fleet) -> np.ndarray:
    dwell = np.array([fleet.svc[r].sum() if r else 0.0 for r in routes])
    return route_times(_lengths(d, anchors, routes), fleet.speed, dwell, fleet.offset)


def _key(d: np.ndarray, anchors: list[int], routes: list[list[int]], fleet: _Fleet) -> tuple[float, float]:
    return plan_key("makespan", _times(d, anchors, routes, fleet), _lengths(d, anchors, routes))


class _Span:
    """The fleet's completion times during a descent, and the makespan without one or two routes."""

    def __init__(self, times: np.ndarray) -> None:
        self.t = times
        self.m = float(times.max())
        self.critical = int(np.argmax(times))
        n = times.size
        order = np.argsort(-times, kind="stable")[:3]
        r = np.arange(n)
        # excl[a, b]: the latest completion time among the routes other than a and b
        excl = np.full((n, n), -np.inf)
        for k in range(order.size - 1, -1, -1):  # the first of the top three that is neither wins
            top = int(order[k])
            keep = (r[:, None] != top) & (r[None, :] != top)
            excl[keep] = times[top]
        self.excl = excl

    def without(self, ra: np.ndarray, rb: np.ndarray) -> np.ndarray:
        """max over the routes other than ``ra`` and ``rb`` (elementwise; -inf if none)."""
        return self.excl[ra, rb]


def _pick(span: _Span, ok: np.ndarray, new_a: np.ndarray, new_b: np.ndarray, floor: np.ndarray,
          d_dist: np.ndarray) -> tuple[float, float, tuple] | None:
    """Best improving candidate of one neighbourhood by (makespan, distance change), or None.

    ``floor``: the makespan of the routes a candidate leaves alone (:meth:`_Span.without`).
    """
    new_m = np.maximum(np.maximum(new_a, new_b), floor)
    tol = TIE * max(span.m, 1e-12)
    lower = ok & (new_m < span.m - tol)
    if lower.any():
        m_best = new_m[lower].min()
        cand = lower & (new_m <= m_best + tol)
    else:
        cand = ok & (new_m <= span.m) & (d_dist < -_IMPROVE)
        if not cand.any():
            return None
    score = np.where(cand, d_dist, np.inf)
    i = np.unravel_index(np.argmin(score), score.shape)
    return float(new_m[i]), float(d_dist[i]), i


def _better_move(a: tuple[float, float] | None, b: tuple[float, float] | None, tol: float) -> bool:
    if a is None:
        return False
    if b is None:
        return True
    return a[0] < b[0] - tol or (a[0] <= b[0] + tol and a[1] < b[1])


def _suffixes(d: np.ndarray, anchors: list[int], routes: list[list[int]], svc: np.ndarray,
              size: int) -> tuple[np.ndarray, np.ndarray]:
    """Per node: distance from it to the end of its route, and service of it and what follows."""
    suf_d = np.zeros(size + 1)
    suf_s = np.zeros(size + 1)
    for a, route in zip(anchors, routes, strict=True):
        if not route:
            continue
        chain = np.array([a, *route], dtype=np.intp)
        legs = d[chain[:-1], chain[1:]]
        suf_d[chain[:-1]] = np.cumsum(legs[::-1])[::-1]
        s = svc[chain[1:]]
        suf_s[chain[1:]] = np.cumsum(s[::-1])[::-1]
        suf_s[chain[0]] = suf_s[chain[1]]
    return suf_d, suf_s


def _relocate_ms(d, st: _Routes, span: _Span, fleet: _Fleet, cap_n, tasks: np.ndarray, cand: np.ndarray, best,
                 max_k: int = 3, pre: tuple[np.ndarray, np.ndarray] | None = None):
    """Relocate stretches of 1-``max_k`` tasks starting at ``tasks`` after the nodes ``cand`` (rows)."""
    end, succ, pred, rid = st.end, st.succ, st.pred, st.rid
    t, s, svc = span.t, fleet.speed, fleet.svc
    u = tasks[:, None]
    valid_v = (cand >= 0) & (cand != end)
    cand_safe = np.where(valid_v, cand, 0)
    sv, rv = succ[cand_safe], rid[cand_safe]
    ru = rid[u]
    p = pred[u]
    seg_ok = np.ones_like(u, dtype=bool)
    w = u
    in_seg = cand_safe == u
    cap_ok = cap_n[rv, u]
    seg_d = np.zeros(u.shape)
    seg_s = svc[u].astype(np.float64)
    same = ru == rv
    rvs = np.maximum(rv, 0)
    floor = span.without(ru, rvs)
    t_u, s_u, t_v, s_v = t[ru], s[ru], t[rvs], s[rvs]
    d_vs = d[cand_safe, sv]
    for k in range(1, max_k + 1):
        if k > 1:
            nxt = succ[w]
            seg_ok = seg_ok & (nxt != end)
            seg_d = seg_d + np.where(seg_ok, d[w, nxt], 0.0)
            seg_s = seg_s + np.where(seg_ok, svc[nxt], 0.0)
            w = np.where(seg_ok, nxt, u)
            in_seg = in_seg | (cand_safe == w)
            cap_ok = cap_ok & cap_n[rv, w]
        s_w = succ[w]
        rem = d[p, u] + d[w, s_w] - d[p, s_w]
        ok = valid_v & seg_ok & ~in_seg & (cand_safe != p) & cap_ok
        if not ok.any():
            continue
        out_a = t_u - (rem + seg_d) / s_u - seg_s
        for rev in (False, True) if k > 1 else (False,):  # one task reversed is the same task
            ins = (d[cand_safe, w] + d[u, sv] + _reversal(pre, u, w) if rev else d[cand_safe, u] + d[w, sv]) - d_vs
            in_same = t_u + (ins - rem) / s_u
            new_a = np.where(same, in_same, out_a)
            new_b = np.where(same, in_same, t_v + (ins + seg_d) / s_v + seg_s)
            got = _pick(span, ok, new_a, new_b, floor, ins - rem)
            if got is not None and _better_move(got[:2], best[0], TIE * span.m):
                i = got[2]
                best = (got[:2], ("relocate", int(tasks[i[0]]), k, int(cand_safe[i]), rev))
    return best


def _swap_ms(d, st: _Routes, span: _Span, fleet: _Fleet, cap_n, tasks: np.ndarray, x: np.ndarray, best):
    succ, pred, rid = st.succ, st.pred, st.rid
    t, s, svc = span.t, fleet.speed, fleet.svc
    u = tasks[:, None]
    is_task = (rid[x] >= 0) & (st.pos[x] >= 0)
    xs = np.where(is_task, x, 0)
    su, pu, sx, px = succ[u], pred[u], succ[xs], pred[xs]
    ru, rx = rid[u], rid[xs]
    ok = is_task & (xs != u) & (su != xs) & (sx != u) & cap_n[rx, u] & cap_n[ru, xs]
    du = d[pu, xs] + d[xs, su] - d[pu, u] - d[u, su]
    dx = d[px, u] + d[u, sx] - d[px, xs] - d[xs, sx]
    same = ru == rx
    rxs = np.maximum(rx, 0)
    new_a = np.where(same, t[ru] + (du + dx) / s[ru], t[ru] + du / s[ru] + svc[xs] - svc[u])
    new_b = np.where(same, new_a, t[rxs] + dx / s[rxs] + svc[u] - svc[xs])
    got = _pick(span, ok, new_a, new_b, span.without(ru, rx), du + dx)
    if got is not None and _better_move(got[:2], best[0], TIE * span.m):
        i = got[2]
        best = (got[:2], ("swap", int(tasks[i[0]]), int(xs[i])))
    return best


def _best_move_ms(d, st: _Routes, span: _Span, fleet: _Fleet, tasks, play, nb, cap_n, tail, suf,
                  active: np.ndarray, pre: tuple[np.ndarray, np.ndarray] | None = None):
    """Best move for (makespan, total distance) over every neighbourhood, or None.

    Moves start from the tasks of the ``active`` routes (n,) only (a re-tender disturbs a
    few routes; the rest were at a local optimum already); the critical route is always active.
    """
    end, succ, pred, rid = st.end, st.succ, st.pred, st.rid
    t, s = span.t, fleet.speed
    best: tuple = (None, None)
    n_anchor = play.size - tasks.size
    on_t = active[rid[tasks]]
    all_tasks = tasks
    tasks, nb_t = tasks[on_t], nb[n_anchor:][on_t]
    if tasks.size:
        best = _relocate_ms(d, st, span, fleet, cap_n, tasks, np.concatenate([nb_t, pred[nb_t]], axis=1), best,
                            pre=pre)
        best = _swap_ms(d, st, span, fleet, cap_n, tasks, nb_t, best)
    # the critical route's tasks: anywhere in the fleet, swapped with any task
    crit = all_tasks[rid[all_tasks] == span.critical]
    if crit.size:
        best = _relocate_ms(d, st, span, fleet, cap_n, crit, np.broadcast_to(play, (crit.size, play.size)), best,
                            max_k=1)
        best = _swap_ms(d, st, span, fleet, cap_n, crit, np.broadcast_to(all_tasks, (crit.size, all_tasks.size)),
                        best)
    on_p = active[rid[play]]
    play, nb = play[on_p], nb[on_p]
    if play.size == 0:
        return best[1]

    q = play[:, None]
    rq = rid[q]
    sq = succ[q]
    # 2-opt inside a list
    y = nb
    sy = succ[y]
    same = (rid[y] == rq) & (y != q) & (y != sq) & (y != pred[q])
    delta = d[q, y] + d[sq, sy] - d[q, sq] - d[y, sy] if pre is None else _two_opt_delta(d, st, q, y, pre)
    new = t[rq] + delta / s[rq]
    got = _pick(span, same, new, new, span.without(rq, rq), delta)
    if got is not None and _better_move(got[:2], best[0], TIE * span.m):
        i = got[2]
        best = (got[:2], ("two_opt", int(play[i[0]]), int(y[i])))

    # 2-opt* between two lists: q keeps its head and takes the tail from xs on
    suf_d, suf_s = suf
    x_is_task = st.pos[y] >= 0
    xs = np.where(x_is_task, y, 0)
    py = pred[xs]
    rx = rid[xs]
    other = x_is_task & (rx != rq) & (rx >= 0)
    cap_ok = tail[xs, np.maximum(rq, 0)] & tail[sq, np.maximum(rx, 0)]
    rxs = np.maximum(rx, 0)
    new_q = t[rq] + (d[q, xs] - d[q, sq] + suf_d[xs] - np.where(sq == end, 0.0, suf_d[sq])) / s[rq] \
        + suf_s[xs] - np.where(sq == end, 0.0, suf_s[sq])
    new_x = t[rxs] + (d[py, sq] - d[py, xs] + np.where(sq == end, 0.0, suf_d[sq]) - suf_d[xs]) / s[rxs] \
        + np.where(sq == end, 0.0, suf_s[sq]) - suf_s[xs]
    delta = d[q, xs] + d[py, sq] - d[q, sq] - d[py, xs]
    got = _pick(span, other & cap_ok, new_q, new_x, span.without(rq, rx), delta)
    if got is not None and _better_move(got[:2], best[0], TIE * span.m):
        i = got[2]
        best = (got[:2], ("two_opt_star", int(play[i[0]]), int(xs[i])))
    return best[1]


def local_search_makespan(d: np.ndarray, anchors: list[int], routes: list[list[int]], cap_n: np.ndarray,
                          fleet: _Fleet, max_moves: int = 100_000,
                          active: np.ndarray | None = None,
                          cache: dict | None = None, *, asym: bool = False,
                          internal: np.ndarray | None = None) -> list[list[int]]:
    """Best-improvement descent to a local optimum of (makespan, total distance); ``d`` is extended.

    ``active`` (n,): the routes whose tasks moves start from (None = all); a route a move
    changes becomes active.  ``cache``: a dict kept across calls on the same tasks (their
    neighbour lists are computed once).
    """
    active = np.ones(len(anchors), dtype=bool) if active is None else active.copy()
    routes = [list(r) for r in routes]
    tasks = np.array(sorted(t for r in routes for t in r), dtype=np.intp)
    if tasks.size == 0:
        return routes
    size = d.shape[0] - 1
    play = np.concatenate([np.array(anchors, dtype=np.intp), tasks])
    cache = {} if cache is None else cache
    if "nb" not in cache or not np.array_equal(cache["play"], play):
        k = min(_K_NEIGHBOURS, play.size - 1)
        sub = _proximity(d, play, internal, asym)
        np.fill_diagonal(sub, np.inf)
        sub[:, : len(anchors)] = np.inf
        cache["play"] = play
        cache["nb"] = play[np.argsort(sub, axis=1)[:, :k]] if k > 0 else np.zeros((play.size, 0), np.intp)
    nb = cache["nb"]
    for _ in range(max_moves):
        st = _Routes(anchors, routes, size)
        span = _Span(_times(d, anchors, routes, fleet))
        suf = _suffixes(d, anchors, routes, fleet.svc, size)
        pre = _prefixes(d, anchors, routes, size) if asym else None
        move = _best_move_ms(d, st, span, fleet, tasks, play, nb, cap_n, _tail_capable(cap_n, routes, size), suf,
                             active | (np.arange(len(anchors)) == span.critical), pre)
        if move is None:
            break
        before = [r[:] for r in routes]
        _apply(move, st, routes)
        active |= np.array([a != b for a, b in zip(before, routes, strict=True)])
    return routes


def _release(d: np.ndarray, routes: list[list[int]], rng: np.random.Generator, critical: int) -> list[int]:
    """Which contracts go back to the pool: the critical route's often, else as for the distance."""
    tasks = [t for r in routes for t in r]
    crit = routes[critical]
    mode = rng.random()
    if mode < 0.25 and crit:
        # part of the critical route: what makes the fleet finish late is re-split
        n_out = int(rng.integers(1, len(crit) + 1))
        return [crit[i] for i in rng.choice(len(crit), n_out, replace=False)]
    if mode < 0.45 and crit:
        # a cluster around one of the critical route's tasks (its neighbours in other routes too)
        cap = len(tasks) // 3 if rng.random() < 0.3 else len(tasks) // 6
        n_out = min(len(tasks) - 1, int(rng.integers(2, max(3, cap) + 1)))
        seed = crit[int(rng.integers(len(crit)))]
        order = np.argsort(d[seed, np.array(tasks)])
        return [tasks[i] for i in order[:n_out]]
    if mode < 0.6 and sum(1 for r in routes if r) > 1:
        busy = [k for k, r in enumerate(routes) if r]
        return list(routes[int(busy[rng.integers(len(busy))])])
    if mode < 0.75:
        n_out = min(len(tasks) - 1, int(rng.integers(2, max(3, len(tasks) // 5) + 1)))
        return [tasks[i] for i in rng.choice(len(tasks), n_out, replace=False)]
    cap = len(tasks) // 3 if rng.random() < 0.3 else len(tasks) // 6
    n_out = min(len(tasks) - 1, int(rng.integers(2, max(3, cap) + 1)))
    seed = tasks[int(rng.integers(len(tasks)))]
    order = np.argsort(d[seed, np.array(tasks)])
    return [tasks[i] for i in order[:n_out]]


def _retender_makespan(d: np.ndarray, anchors: list[int], routes: list[list[int]], cap_n: np.ndarray,
                       rng: np.random.Generator, size: int, fleet: _Fleet) -> tuple[list[list[int]], np.ndarray]:
    """Release contracts and re-award each where it raises the running makespan least, then
    cheapest (three times in ten: where its robot then finishes earliest, then cheapest)."""
    times = _times(d, anchors, routes, fleet)
    released = _release(d, routes, rng, int(np.argmax(times)))
    out = set(released)
    touched = np.array([any(t in out for t in r) for r in routes])
    routes = [[t for t in r if t not in out] for r in routes]
    times = _times(d, anchors, routes, fleet)
    span = float(times.max())
    n = len(anchors)
    # now and then re-insert for balance (each where its robot finishes earliest) instead:
    # another kind of plan to descend from
    balance = rng.random() < 0.3
    for t in rng.permutation(released):
        # every gap of every route at once: prev -> next, the route it is in, its position
        prev = np.concatenate([np.array([a, *r], dtype=np.intp) for a, r in zip(anchors, routes, strict=True)])
        nxt = np.concatenate([np.array([*r, size], dtype=np.intp) for r in routes])
        lens = np.array([len(r) + 1 for r in routes])
        starts = np.concatenate(([0], np.cumsum(lens)[:-1]))
        delta = d[prev, t] + d[t, nxt] - d[prev, nxt]
        rid = np.repeat(np.arange(n), lens)
        delta = np.where(cap_n[rid, t], delta, np.inf)
        best_p = np.array([int(np.argmin(delta[a:a + k])) for a, k in zip(starts, lens, strict=True)])
        extra = delta[starts + best_p]
        own = times + extra / fleet.speed + fleet.svc[t]
        finish = own if balance else np.maximum(span, own)
        low = finish.min()
        cand = np.flatnonzero(finish <= low + TIE * span)
        r = int(cand[np.argmin(extra[cand])])
        routes[r].insert(int(best_p[r]), int(t))
        touched[r] = True
        times[r] += extra[r] / fleet.speed[r] + fleet.svc[t]
        span = max(span, float(times[r]))
    return routes, touched


def _polish_makespan(d: np.ndarray, anchors: list[int], routes: list[list[int]], cap_n: np.ndarray,
                     rng: np.random.Generator, rounds: int, fleet: _Fleet, patience: int,
                     asym: bool = False, internal: np.ndarray | None = None,
                     stop: Callable[[], bool] | None = None) -> list[list[int]]:
    """Descent, then ``rounds`` re-tenders from the best plan so far; past ``patience``
    rounds, it stops once ``patience`` rounds in a row found nothing better."""
    size = d.shape[0] - 1
    best, best_key = [list(r) for r in routes], _key(d, anchors, routes, fleet)
    cache: dict = {}
    routes = local_search_makespan(d, anchors, routes, cap_n, fleet, cache=cache, asym=asym, internal=internal)
    key = _key(d, anchors, routes, fleet)
    if not better(best_key, key, 0.0):  # a descent never is worse than what came in; be sure
        best, best_key = routes, key
    if sum(len(r) for r in routes) < 3:
        return best
    last = 0
    for k in range(rounds):
        if (k >= patience and k - last >= patience) or (stop is not None and stop()):
            break
        trial, touched = _retender_makespan(d, anchors, best, cap_n, rng, size, fleet)
        trial = local_search_makespan(d, anchors, trial, cap_n, fleet, active=touched, cache=cache,
                                      asym=asym, internal=internal)
        key = _key(d, anchors, trial, fleet)
        if better(key, best_key):
            best, best_key, last = trial, key, k
    return best
