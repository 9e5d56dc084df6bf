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
nodes), best improvement first.  The objective is the total distance (9).
"""

from __future__ import annotations

import numpy as np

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
               cap_n: np.ndarray, tail: np.ndarray):
    """Best improving move over all neighbourhoods, or None at a local optimum."""
    end = st.end
    succ, pred, rid = st.succ, st.pred, st.rid
    best = (-_IMPROVE, None)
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
        ins_r = d[cand_safe, w] + d[u, sv] - d[cand_safe, sv]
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
    delta = np.where(same, d[q, y] + d[sq, sy] - d[q, sq] - d[y, sy], np.inf)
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


def _apply(move: tuple, st: _Routes, routes: list[list[int]]) -> None:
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
                 max_moves: int = 100_000) -> list[list[int]]:
    """Best-improvement descent to a local optimum of the total distance; ``d`` is extended."""
    routes = [list(r) for r in routes]
    tasks = np.array(sorted(t for r in routes for t in r), dtype=np.intp)
    if tasks.size == 0:
        return routes
    size = d.shape[0] - 1
    play = np.concatenate([np.array(anchors, dtype=np.intp), tasks])
    k = min(_K_NEIGHBOURS, play.size - 1)
    sub = d[np.ix_(play, play)].copy()
    np.fill_diagonal(sub, np.inf)
    sub[:, : len(anchors)] = np.inf  # nothing is inserted before an anchor
    nb = play[np.argsort(sub, axis=1)[:, :k]] if k > 0 else np.zeros((play.size, 0), np.intp)
    for _ in range(max_moves):
        st = _Routes(anchors, routes, size)
        move = _best_move(d, st, tasks, play, nb, cap_n, _tail_capable(cap_n, routes, size))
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
        n_out = int(min(len(tasks) - 1, rng.integers(2, max(3, len(tasks) // 5) + 1)))
        released = [tasks[i] for i in rng.choice(len(tasks), n_out, replace=False)]
    else:
        # a cluster around a seed task: small most of the time, now and then a third
        cap = len(tasks) // 3 if rng.random() < 0.3 else len(tasks) // 6
        n_out = int(min(len(tasks) - 1, rng.integers(2, max(3, cap) + 1)))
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
) -> list[list[int]]:
    """Improve the pending lists (after each anchor) for total distance; returns new lists.

    ``capable_tasks`` is the (n, m) mask of (4); task node = n_robots + task index.
    ``retender_rounds`` defaults to a budget that grows with the number of tasks.
    """
    size = dist.shape[0]
    d = _extended(dist)
    cap_n = np.zeros((capable_tasks.shape[0], size + 1), dtype=bool)
    cap_n[:, n_robots:size] = capable_tasks
    routes = local_search(d, anchors, [[int(t) for t in p] for p in pending], cap_n)
    n_tasks = sum(len(r) for r in routes)
    if n_tasks < 3:
        return routes
    rounds = retender_rounds if retender_rounds is not None else int(min(400, 40 + 2 * n_tasks))
    best, best_cost = routes, _total(d, anchors, routes)
    for _ in range(rounds):
        trial = local_search(d, anchors, _retender(d, anchors, best, cap_n, rng, size), cap_n)
        cost = _total(d, anchors, trial)
        if cost < best_cost - _IMPROVE:
            best, best_cost = trial, cost
    return best
