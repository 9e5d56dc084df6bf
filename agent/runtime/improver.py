"""The improvement step's search, off the agent's loop.

The search (:func:`tendernet.agent.roles.improve.search_routes`) takes seconds on a few
hundred jobs.  Run inside the agent's loop it stopped the robot from answering anything
(calls for bids of other orders, awards, liveliness) for that long, and a thread does
not help: the search is numpy on small arrays, so it holds the GIL in long stretches
(measured: event latency p99 49 ms, max 113 ms at the default switch interval).  So
:class:`ProcessImprover` runs it in a worker process of its own (spawned, never forked:
the agent holds a Zenoh session, ZENOH.md pitfall 3), started when a tender begins so
its start-up overlaps the auction, and gone once its search is answered.  The loop only
polls a pipe.  :class:`InlineImprover` runs the search at once, in the caller: for
agents on a fake network (unit tests) whose clock is not the wall's.

Both take a seed, not a generator, so the same search gives the same plan either way.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import time
from collections.abc import Callable
from multiprocessing.connection import Connection
from typing import Protocol

import numpy as np

from tendernet.agent.roles.improve import TransferSearch, search_routes

Routes = list[list[int]]
# After its budget a search gets this much more (a re-tender in progress, a loaded
# machine, the worker's own start) before it is given up and its worker stopped.
GRACE_S = 15.0
RETIRE_S = 5.0  # a worker told to leave that is still there this long after is stopped


# The budget is processor time of the worker, and the wall clock bounds it at this many
# times the budget: on a loaded machine the wall budget alone left the search a fraction of
# a core (10 x 200 beside a chaos campaign: 30.73-32.30 where a quiet core finds 30.61-30.90).
WALL_FACTOR = 2.0


def run_search(search: TransferSearch, seed: int, budget_s: float | None,
               clock: Callable[[], float] = time.monotonic,
               cpu: Callable[[], float] = time.process_time) -> Routes:
    """One search, bounded by ``budget_s`` of the process's ``cpu`` time from its start and
    by :data:`WALL_FACTOR` times that of ``clock`` (None: its round budget only)."""
    stop = None
    if budget_s is not None:
        cpu_end, wall_end = cpu() + budget_s, clock() + WALL_FACTOR * budget_s

        def stop() -> bool:
            return cpu() >= cpu_end or clock() >= wall_end

    return search_routes(search, np.random.default_rng(seed), stop)


class Improver(Protocol):
    failures: list[str]  # why searches failed since the caller last looked (it logs and clears them)

    def warm(self) -> None:
        """A search is coming: get ready (start a worker)."""

    def submit(self, tag: str, search: TransferSearch, seed: int, budget_s: float | None) -> None: ...

    def done(self, now: float) -> list[tuple[str, Routes | None]]:
        """Searches that ended since the last call: (tag, routes), routes None if it failed."""
        ...

    def close(self) -> None: ...


class InlineImprover:
    """Searches in the caller, at submit (the budget is not applied: the caller's clock may be fake)."""

    def __init__(self) -> None:
        self._done: list[tuple[str, Routes | None]] = []
        self.failures: list[str] = []

    def warm(self) -> None:
        pass

    def submit(self, tag: str, search: TransferSearch, seed: int, budget_s: float | None) -> None:
        self._done.append((tag, run_search(search, seed, None)))

    def done(self, now: float) -> list[tuple[str, Routes | None]]:
        out, self._done = self._done, []
        return out

    def close(self) -> None:
        pass


def _serve(conn: Connection) -> None:
    """The worker: answer searches until told to stop (None) or the agent is gone."""
    while True:
        try:
            job = conn.recv()
        except (EOFError, OSError):
            return
        if job is None:
            return
        tag, search, seed, budget_s = job
        try:
            conn.send((tag, run_search(search, seed, budget_s)))
        except Exception as exc:  # reported, not raised: the agent goes on without the transfers
            conn.send((tag, f"{type(exc).__name__}: {exc}"))


class ProcessImprover:
    """One worker process at a time, spawned on demand, ended when idle (its memory is not kept)."""

    def __init__(self, clock: Callable[[], float] = time.monotonic) -> None:
        self.clock = clock
        self._proc: multiprocessing.process.BaseProcess | None = None
        self._conn: Connection | None = None
        self._waiting: dict[str, float] = {}  # tag -> give up at
        self.failures: list[str] = []  # why searches failed (the agent logs them)
        self._retiring: list[tuple[multiprocessing.process.BaseProcess, float]] = []  # (worker, stop it by)

    def warm(self) -> None:
        if self._proc is not None and self._proc.is_alive():
            return
        ctx = multiprocessing.get_context("spawn")
        ours, theirs = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(theirs,), name="tendernet-improve", daemon=True)
        proc.start()
        theirs.close()
        self._proc, self._conn = proc, ours

    def submit(self, tag: str, search: TransferSearch, seed: int, budget_s: float | None) -> None:
        self.warm()
        assert self._conn is not None
        self._conn.send((tag, search, seed, budget_s))
        self._waiting[tag] = self.clock() + WALL_FACTOR * (budget_s or 0.0) + GRACE_S

    def done(self, now: float) -> list[tuple[str, Routes | None]]:
        out: list[tuple[str, Routes | None]] = []
        if self._retiring:
            self._reap(now)
        conn = self._conn
        try:
            while conn is not None and self._waiting and conn.poll():
                tag, result = conn.recv()
                self._waiting.pop(tag, None)
                if isinstance(result, str):
                    self.failures.append(result)
                    result = None
                out.append((tag, result))
        except (EOFError, OSError):  # the worker died: every search in flight failed
            self.failures.append("the improvement worker exited")
            out += [(tag, None) for tag in self._waiting]
            self._waiting.clear()
            self._stop()
        late = [tag for tag, at in self._waiting.items() if now >= at]
        if late:  # it hangs or starves: give up on it (a new worker serves the next search)
            self.failures.append(f"no answer within the budget and {GRACE_S:g} s")
            out += [(tag, None) for tag in late]
            self._waiting.clear()
            self._stop()
        if not self._waiting and out:
            self._stop()  # idle: its memory goes back; the next tender warms a new one
        return out

    def _stop(self) -> None:
        """Tell the worker to leave; it is reaped by later calls, never waited for in the loop."""
        proc, conn = self._proc, self._conn
        self._proc = self._conn = None
        if conn is not None:
            with contextlib.suppress(OSError, ValueError):
                conn.send(None)
            conn.close()
        if proc is not None:
            self._retiring.append((proc, self.clock() + RETIRE_S))

    def _reap(self, now: float) -> None:
        keep = []
        for proc, by in self._retiring:
            if not proc.is_alive():
                proc.join(0)
            elif now >= by:
                proc.terminate()  # ours, by its own handle (PID); a busy search does not read the pipe
                keep.append((proc, now + RETIRE_S))
            else:
                keep.append((proc, by))
        self._retiring = keep

    def close(self) -> None:
        self._waiting.clear()
        self._stop()
        for proc, _ in self._retiring:
            proc.join(timeout=0.5)
            if proc.is_alive():
                proc.terminate()
                proc.join(timeout=1.0)
        self._retiring = []
