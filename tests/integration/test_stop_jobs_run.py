"""`tendernet run` with jobs that have stops, in the paper's warehouse, with the twin as ground truth.

Each order job picks at its ``at`` and at every stop but the last, and places everything
at its last stop, in the picking area.  The twin's event log must show every point of
every job reached once, by the robot that holds the job, in the job's order; every
pick there once with its pieces; and one place of all of them at the picking area.
"""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np
import pytest

from tendernet.agent.planning.jobs import job_route
from tendernet.agent.runtime.run import run_instance
from tendernet.protocol.instance import Instance, Robot, Task
from tendernet.protocol.twinlog import read_events
from tendernet.protocol.types import Stop
from tendernet.sim2d.layout import load_layout

pytestmark = pytest.mark.slow

# drop-off points in the paper-warehouse's picking zone (30..52 x 1..7), one per job: a
# robot stays where its last job ended, so a shared point would be blocked by whoever
# finished there first (the twin's business, not this test's)
DROPS = [(32.0 + 5.0 * j, 4.0) for j in range(4)]


def _aisle_points(k: int, seed: int) -> list[tuple[float, float]]:
    boxes = load_layout("paper-warehouse").boxes()
    rng = np.random.default_rng(seed)
    pts: list[tuple[float, float]] = []
    while len(pts) < k:
        p = rng.random(2) * (50, 30) + (2, 9)  # the storage area and its aisles
        if not ((p[0] > boxes[:, 0] - 0.3) & (p[0] < boxes[:, 2] + 0.3) & (p[1] > boxes[:, 1] - 0.3)
                & (p[1] < boxes[:, 3] + 0.3)).any():
            pts.append((round(float(p[0]), 2), round(float(p[1]), 2)))
    return pts


def _instance() -> Instance:
    pts = iter(_aisle_points(12, seed=11))
    tasks = []
    for j, n_picks in enumerate((3, 2, 3, 2)):
        first = next(pts)
        picks = [Stop(at=next(pts), service_s=6.5 * (1 + k % 2), pieces=1 + k % 2) for k in range(n_picks - 1)]
        at_pieces = 1 + j % 2
        drop = Stop(at=DROPS[j], service_s=6.5 * (at_pieces + sum(s.pieces for s in picks)))
        tasks.append(Task(id=f"order{j}", kind="pick", at=first, requires={"grasp": 1}, service_s=6.5 * at_pieces,
                          pieces=at_pieces, stops=[*picks, drop]))
    robots = [Robot(id=f"CR{k}", start=(5.0 + 4 * k, 41.0), speed=1.5, capabilities={"move": 1, "grasp": 1})
              for k in range(3)]
    return Instance(name="warehouse-orders", robots=robots, tasks=tasks, layout="paper-warehouse")


def test_run_visits_every_stop_and_picks_and_places_each_piece_once(tmp_path):
    inst = _instance()
    report = run_instance(inst, layout="paper-warehouse", speedup=40.0, workdir=tmp_path)
    events = read_events(tmp_path / "events.jsonl")
    holder = {j: rid for rid, route in report.plan.routes.items() for j in route}
    assert sorted(holder) == sorted(t.id for t in inst.tasks)
    by_job: dict[str, list] = defaultdict(list)
    for e in events:
        if e.job_id and e.kind in ("arrived", "pick", "place"):
            by_job[e.job_id].append(e)
    for task in inst.tasks:
        evs = by_job[task.id]
        assert {e.robot for e in evs} == {holder[task.id]}, task.id  # one robot did the whole job
        points = job_route(task.at, task.stops)
        arrived = [(e.x, e.y) for e in evs if e.kind == "arrived"]
        assert len(arrived) == len(points), (task.id, arrived)  # every point reached, once
        for (x, y), p in zip(arrived, points, strict=True):
            assert math.dist((x, y), p) < 0.3, (task.id, (x, y), p)  # in the job's order
        picks = [e for e in evs if e.kind == "pick"]
        expected = [task.pieces, *(s.pieces for s in task.stops[:-1])]  # `at` picks the task's own pieces
        assert [e.pieces for e in picks] == expected, task.id
        for e, p in zip(picks, points[:-1], strict=True):
            assert math.dist((e.x, e.y), p) < 0.3  # picked where the stop is
        places = [e for e in evs if e.kind == "place"]
        assert len(places) == 1 and places[0].pieces == sum(expected), task.id  # everything, once
        assert math.dist((places[0].x, places[0].y), task.stops[-1].at) < 0.3
    # the plan counts each job's internal route, and physics is never beaten
    assert report.plan.total_distance > sum(
        float(np.sqrt((np.diff(job_route(t.at, t.stops), axis=0) ** 2).sum(axis=1)).sum()) for t in inst.tasks) - 1e-6
    assert all(report.completion_s[r] >= report.lower_bound_s.get(r, 0.0) - 1e-6 for r in report.completion_s)


def test_an_agent_killed_inside_a_job_resumes_it_without_picking_again(tmp_path):
    """SIGKILL the robot's agent after its second pick, start it again: the twin's log shows
    each pick once (the step log and the twin's run-once command ids), the job done once."""
    from tendernet.agent.roles.steplog import StepLog
    from tendernet.agent.runtime.feeder import FleetClient, jobs_of
    from tendernet.agent.runtime.procs import Fleet
    from tendernet.agent.runtime.run import run_fleet_config

    pts = _aisle_points(4, seed=5)
    task = Task(id="order0", kind="pick", at=pts[0], service_s=6.5,
                stops=[Stop(at=pts[1], pieces=1), Stop(at=pts[2], pieces=2), Stop(at=pts[3], pieces=1),
                       Stop(at=DROPS[0])])
    inst = Instance(name="restart", robots=[Robot(id="CR0", start=(5.0, 41.0), speed=1.5)], tasks=[task],
                    layout="paper-warehouse")
    config = run_fleet_config(inst, "paper-warehouse", 10.0, "restart")
    events_path = tmp_path / "events.jsonl"
    fleet = Fleet(config, tmp_path)
    steps = tmp_path / "CR0.journal.json.steps"
    key = StepLog.key("o", "order0")

    def step() -> int:
        got = StepLog(steps).get(key) if steps.exists() else None
        return -1 if got is None else got[0]

    try:
        fleet.start_twin(events_path, tmp_path / "record.json")
        fleet.start()
        with FleetClient(config, supervisor=fleet) as client:
            client.wait_ready(twin=True)
            client.wait_allocated(client.order("o", jobs_of(inst, 0)), 60.0)
            # steps: goto, pick (at); goto, pick (stop 1); goto, pick (stop 2) = index 5 ...
            fleet.wait_for(lambda: step() >= 5, 90.0, "the robot never got to its third pick")
            fleet.kill("CR0")
            killed_at = step()
            fleet.start_one("CR0")
            client.wait_done({"o": {"order0"}}, 120.0)
    finally:
        fleet.stop()
    assert killed_at >= 5
    evs = [e for e in read_events(events_path) if e.job_id == "order0"]
    picks = [e.pieces for e in evs if e.kind == "pick"]
    assert picks == [1, 1, 2, 1], picks  # each pick once, none repeated after the restart
    places = [e.pieces for e in evs if e.kind == "place"]
    assert places == [5]
    assert not StepLog(steps).get(key)  # forgotten once the result went out
