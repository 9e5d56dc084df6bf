"""The twin as its own process: executing plans, driver conformance, ground truth."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.runtime.run import run_instance
from tendernet.protocol.twinlog import read_events, read_record

pytestmark = pytest.mark.slow


def test_run_executes_every_job_once_and_respects_the_bounds(tmp_path):
    inst = load_instance("paper-fig10")
    report = run_instance(inst, layout="open", speedup=20.0, workdir=tmp_path)
    events = read_events(tmp_path / "events.jsonl")
    # ground truth: each job's point was driven to by exactly one robot, once
    arrived = [(e.robot, e.job_id) for e in events if e.kind == "arrived"]
    jobs = [j for _, j in arrived]
    assert sorted(jobs) == sorted(t.id for t in inst.tasks)
    for rid, route in report.plan.routes.items():
        assert [j for r, j in arrived if r == rid] == route  # in the order the plan says
        bound = report.lower_bound_s.get(rid, 0.0)
        assert report.completion_s[rid] >= bound - 1e-6  # never faster than physics allows
        assert report.completion_s[rid] <= bound * 1.6 + 5.0  # and not wildly slower
    # Robots start on their first contract while the auction goes on, so later awards are
    # priced from where they have got to: close to, not always equal to, the offline plan.
    assert report.plan.total_distance <= 46.64 * 1.15


def test_run_on_the_warehouse_never_passes_through_a_shelf(tmp_path):
    from tendernet.protocol.instance import Instance, Robot, Task
    from tendernet.sim2d.layout import load_layout
    from tendernet.sim2d.roadmap import segments_blocked

    layout = load_layout("paper-warehouse")
    rng = np.random.default_rng(3)
    boxes = layout.boxes()
    pts = []
    while len(pts) < 14:  # pick points in the aisles
        p = rng.random(2) * (54, 45)
        if not ((p[0] > boxes[:, 0] - 0.2) & (p[0] < boxes[:, 2] + 0.2) & (p[1] > boxes[:, 1] - 0.2)
                & (p[1] < boxes[:, 3] + 0.2)).any():
            pts.append(p)
    robots = [Robot(id=f"CR{k}", start=(5.0 + 4 * k, 41.0), speed=1.5, capabilities={"move": 1, "grasp": 1})
              for k in range(3)]
    tasks = [Task(id=f"p{k}", at=(round(float(x), 2), round(float(y), 2)), kind="pick", requires={"grasp": 1})
             for k, (x, y) in enumerate(pts)]
    inst = Instance(name="warehouse-picks", robots=robots, tasks=tasks, metric="euclidean")
    report = run_instance(inst, layout="paper-warehouse", speedup=40.0, workdir=tmp_path)
    record = read_record(tmp_path / "record.json")
    shelves = load_layout("paper-warehouse").boxes(0.0)
    for rid, trail in record.trails.items():
        xy = np.array([[x, y] for _, x, y in trail])
        assert not segments_blocked(xy[:-1], xy[1:], shelves).any(), rid
    events = read_events(tmp_path / "events.jsonl")
    picks = [e for e in events if e.kind == "pick"]
    assert len(picks) == len(tasks)  # the arm worked once per job
    assert sorted(e.job_id for e in picks) == sorted(t.id for t in tasks)
    dwell = [e.dwell_s for e in picks]
    assert all(5.0 <= d <= 8.0 for d in dwell)  # one piece each: 5-8 s
    assert all(report.completion_s[r] >= report.lower_bound_s.get(r, 0.0) - 1e-6 for r in report.completion_s)


def test_world_rejects_a_bad_layout_in_one_line(tmp_path):
    fleet = tmp_path / "f.json"
    fleet.write_text(json.dumps({"name": "x", "robots": [{"id": "r", "start": [0, 0], "listen": "tcp/127.0.0.1:1"}],
                                 "twin": {"listen": "tcp/127.0.0.1:2"}}))
    res = subprocess.run([sys.executable, "-m", "tendernet.agent", "world", "--config", str(fleet), "--layout", "nope"],
                         capture_output=True, text=True, timeout=60)
    assert res.returncode == 2
    assert res.stderr.strip().count("\n") == 0 and "nope" in res.stderr


def test_twin_driver_passes_the_conformance_kit(tmp_path):
    """The kit every driver must pass, run against TwinDriver and a real twin process."""
    import time

    from tendernet.agent.drivers.conformance import Harness, run_all
    from tendernet.agent.drivers.twin import TwinDriver
    from tendernet.agent.runtime.procs import free_ports
    from tendernet.protocol.bus import Bus, peer_config
    from tendernet.protocol.fleet import FleetConfig, RobotEntry, TwinSettings, dump_fleet

    p_robot, p_twin = free_ports(2)
    cfg = FleetConfig(name="conf", robots=[RobotEntry(id="R1", start=(2.0, 2.0), speed=1.5,
                                                      listen=f"tcp/127.0.0.1:{p_robot}")],
                      twin=TwinSettings(listen=f"tcp/127.0.0.1:{p_twin}", layout="open", speedup=10.0))
    path = dump_fleet(cfg, tmp_path / "fleet.json")
    twin = subprocess.Popen([sys.executable, "-m", "tendernet.agent", "world", "--config", str(path)],
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        with Bus(peer_config([f"tcp/127.0.0.1:{p_robot}"], [f"tcp/127.0.0.1:{p_twin}"])) as tr:
            driver = TwinDriver(tr, "conf", "R1")
            run_all(Harness(driver=driver, wait=time.sleep, start=(2.0, 2.0), reachable=(6.0, 5.0)))
    finally:
        twin.terminate()
        twin.wait(timeout=15)


def test_replay_draws_frames_a_gif_and_a_gantt_chart(tmp_path):
    from tendernet.sim2d.layout import load_layout
    from tendernet.sim2d.server import write_record
    from tendernet.sim2d.world import RobotSpec, World

    world = World(load_layout("paper-warehouse"), [RobotSpec("a", (6.0, 10.5)), RobotSpec("b", (20.0, 40.0))])
    trails = {"a": [], "b": []}
    world.goto("a", (6.0, 15.5), "a.j1.goto.1", job_id="j.1")  # ids may hold dots
    world.goto("b", (40.0, 5.0), "b.j2.goto.1", job_id="j2")
    while any(r.mode != "idle" for r in world.robots.values()):
        world.step()
        for rid, r in world.robots.items():
            trails[rid].append([world.time, *r.body.position])
    world.work("a", "pick", 1, "a.j1.work.2")
    world.run_until_idle()
    record = tmp_path / "run.json"
    write_record(record, world, trails)
    res = subprocess.run([sys.executable, "-m", "tendernet.agent", "replay", str(record),
                          "--out", str(tmp_path / "pics"), "--frames", "3"],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    pics = tmp_path / "pics"
    assert (pics / "gantt.png").read_bytes()[:4] == b"\x89PNG"
    assert (pics / "run.gif").read_bytes()[:3] == b"GIF"
    assert len(list(pics.glob("frame-*.png"))) == 3
    bad = subprocess.run([sys.executable, "-m", "tendernet.agent", "replay", str(tmp_path / "nope.json")],
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and bad.stderr.strip().count("\n") == 0


def test_run_of_a_shipped_instance_drives_in_its_own_layout(tmp_path):
    """paper-sec41 names the section 4.1 scene: `tendernet run` drives there, inside its walls, round its boxes."""
    from tendernet.sim2d.layout import load_layout
    from tendernet.sim2d.roadmap import segments_blocked

    res = subprocess.run([sys.executable, "-m", "tendernet.agent", "run", "paper-sec41", "--json", "--speedup", "40",
                          "--keep", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    record = read_record(tmp_path / "record.json")
    assert record.layout == "paper-sec41"
    layout = load_layout("paper-sec41")
    (ox, oy), (w, h) = layout.origin, layout.size
    for rid, trail in record.trails.items():
        xy = np.array([[x, y] for _, x, y in trail])
        assert ((xy[:, 0] >= ox) & (xy[:, 0] <= ox + w) & (xy[:, 1] >= oy) & (xy[:, 1] <= oy + h)).all(), rid
        assert not segments_blocked(xy[:-1], xy[1:], layout.boxes(0.0)).any(), rid
