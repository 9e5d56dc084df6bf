"""The planning problem as arrays, and each robot's task list as the planner sees it.

Node numbering: robots' start points are nodes 0..n-1, tasks are nodes n..n+m-1, so a
single distance matrix serves every formula.  Task j (0-based in the instance) is node
``n + j``.  A job with stops is one node too: ``dist[i, j]`` is the travel from the end
of i to the start of j plus j's internal route (:mod:`~tendernet.agent.planning.jobs`),
so the matrix is asymmetric when any task has stops; ``service`` is all of a job's dwell.

Planning is pure: arrays in, arrays out.  Reading an instance file, and pricing travel
around a layout's shelves, happen outside (``tendernet.agent.planner`` and
``tendernet.agent.costs``); they hand over a finished distance matrix.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from tendernet.agent.planning.distance import Metric, distance_matrix
from tendernet.agent.planning.route import route_cost


@dataclass(frozen=True)
class Problem:
    dist: np.ndarray  # (N, N) node distances, N = n_robots + n_tasks
    coords: np.ndarray  # (N, 2)
    speed: np.ndarray  # (n,)
    capable: np.ndarray  # (n, m) formula (4)
    task_kind: list[str]  # (m,)
    wave: np.ndarray  # (m,)
    service: np.ndarray  # (m,) arm dwell per task, seconds
    robot_ids: list[str]
    task_ids: list[str]
    metric: Metric = "euclidean"
    waves_after: str = "allocated"
    internal: np.ndarray | None = None  # (N,) internal route length per node (jobs.py), None = all points
    # (n,) s/m each robot's loaded legs take beyond empty ones (jobs.loaded_factor); ``service``
    # carries the fleet's mean of it times each job's internal route; None = no surcharge
    loaded: np.ndarray | None = None

    @property
    def n_robots(self) -> int:
        return len(self.robot_ids)

    @property
    def n_tasks(self) -> int:
        return len(self.task_ids)

    def node(self, task: int) -> int:
        return self.n_robots + task

    def task_of(self, node: int) -> int:
        return node - self.n_robots


def problem_from_arrays(
    starts: np.ndarray,
    points: np.ndarray,
    *,
    metric: Metric = "euclidean",
    dist: np.ndarray | None = None,
    speed: np.ndarray | None = None,
    capable_mask: np.ndarray | None = None,
    wave: np.ndarray | None = None,
    service: np.ndarray | None = None,
    task_kind: list[str] | None = None,
    waves_after: str = "allocated",
    robot_ids: list[str] | None = None,
    task_ids: list[str] | None = None,
    internal: np.ndarray | None = None,
) -> Problem:
    """A :class:`Problem` from robot start points (n, 2) and task points (m, 2).

    ``dist`` (n + m, n + m) is the travel cost between the nodes (starts, then tasks),
    e.g. shortest paths around obstacles computed by the caller; None = ``metric`` on the
    points (formula (5), or the straight line).  ``capable_mask`` (n, m) is formula (4)
    (default: everyone can do everything).  Ids default to ``Robot1..`` and ``0..``.
    ``internal`` (n + m,): the internal route length folded into ``dist`` per node, for
    jobs with stops (``jobs.node_matrix``); None = every node is a point.
    """
    starts = np.asarray(starts, dtype=np.float64).reshape(-1, 2)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    n, m = len(starts), len(points)
    coords = np.vstack([starts, points])
    if dist is None:
        dist = distance_matrix(coords, metric=metric)
    else:
        dist = np.asarray(dist, dtype=np.float64)
        if dist.shape != (n + m, n + m):
            raise ValueError(f"dist of shape {dist.shape} not understood (expected {(n + m, n + m)}).")
    if robot_ids is not None and len(robot_ids) != n:
        raise ValueError(f"{len(robot_ids)} robot ids for {n} robots not understood.")
    if task_ids is not None and len(task_ids) != m:
        raise ValueError(f"{len(task_ids)} task ids for {m} tasks not understood.")
    return Problem(
        dist=dist,
        coords=coords,
        speed=np.ones(n) if speed is None else np.asarray(speed, dtype=np.float64),
        capable=np.ones((n, m), dtype=bool) if capable_mask is None else np.asarray(capable_mask, bool),
        task_kind=["move"] * m if task_kind is None else list(task_kind),
        wave=np.zeros(m, dtype=np.intp) if wave is None else np.asarray(wave, dtype=np.intp),
        service=np.zeros(m) if service is None else np.asarray(service, dtype=np.float64),
        robot_ids=[f"Robot{i + 1}" for i in range(n)] if robot_ids is None else list(robot_ids),
        task_ids=[str(j) for j in range(m)] if task_ids is None else list(task_ids),
        metric=metric,
        waves_after=waves_after,
        internal=None if internal is None else np.asarray(internal, dtype=np.float64),
    )


@dataclass
class TaskList:
    """One robot's list S_i, split the way the auction must treat it.

    ``done``: tasks completed in earlier waves (the robot now stands at the last one);
    ``executing``: the task it is doing now, which stays first and is never re-ordered;
    ``pending``: the re-orderable rest, in execution order.  All are node ids.
    """

    robot: int
    done: list[int] = field(default_factory=list)
    executing: int | None = None
    pending: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.intp))

    @property
    def position(self) -> int:
        """Where the robot stands: its start node, or the last completed task."""
        return self.done[-1] if self.done else self.robot

    @property
    def anchor(self) -> int:
        """The start of the re-orderable part: the executing task, else the position."""
        return self.position if self.executing is None else self.executing

    def committed(self, dist: np.ndarray) -> float:
        """Cost from the position to the anchor (the executing task's leg)."""
        return 0.0 if self.executing is None else float(dist[self.position, self.executing])

    def open_tasks(self) -> list[int]:
        head = [] if self.executing is None else [self.executing]
        return head + [int(t) for t in self.pending]

    def cost(self, dist: np.ndarray) -> float:
        """C(i, S) of (8) over the open list (what is still to drive)."""
        return self.committed(dist) + route_cost(dist, self.anchor, self.pending)

    def full_route(self) -> list[int]:
        return list(self.done) + self.open_tasks()

    def start_executing(self) -> None:
        """A wave was released while the robot works: its first open task is now fixed."""
        if self.executing is None and self.pending.size:
            self.executing, self.pending = int(self.pending[0]), self.pending[1:].copy()

    def complete_all(self) -> list[int]:
        """Every open task was done (waves_after = completed); returns them."""
        finished = self.open_tasks()
        self.done.extend(finished)
        self.executing, self.pending = None, np.zeros(0, dtype=np.intp)
        return finished
