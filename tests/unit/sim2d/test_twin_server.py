"""The twin server's command handling, without a network (a recording bus stands in)."""

from __future__ import annotations

from tendernet.protocol.fleet import FleetConfig, RobotEntry, TwinSettings
from tendernet.protocol.messages import DriveCommand, DriveEvent, decode
from tendernet.sim2d import server as server_mod
from tendernet.sim2d.server import TwinServer, world_for


class RecordingBus:
    def __init__(self) -> None:
        self.sent: list[tuple[str, object]] = []

    def put(self, key: str, payload: bytes) -> bool:
        self.sent.append((key, decode(payload)))
        return True


def _server() -> TwinServer:
    cfg = FleetConfig(name="t", robots=[RobotEntry(id="R1", start=(2.0, 2.0), speed=1.5,
                                                   listen="tcp/127.0.0.1:1")],
                      twin=TwinSettings(listen="tcp/127.0.0.1:2", layout="open"))
    return TwinServer(cfg, world_for(cfg), speedup=10.0)


def _cmd(cmd_id: str, action: str = "goto", **kw) -> DriveCommand:
    return DriveCommand(sender="R1", msg_id=cmd_id, robot="R1", cmd_id=cmd_id, action=action, **kw)


def test_a_repeated_command_runs_once_and_its_completion_is_repeated():
    srv, bus = _server(), RecordingBus()
    srv._apply(_cmd("c1", x=3.0, y=2.0, job_id="j.1"), bus)
    srv._apply(_cmd("c1", x=3.0, y=2.0, job_id="j.1"), bus)  # in flight: nothing new
    assert [e.kind for e in srv.world.events] == ["goto"] and srv.world.events[0].job_id == "j.1"
    srv.world.run_until_idle()
    srv._finish(srv.world.events[-1], bus)
    srv._apply(_cmd("c1", x=3.0, y=2.0), bus)  # done: the same completion again
    done = [m for _, m in bus.sent if isinstance(m, DriveEvent)]
    assert [d.kind for d in done] == ["arrived", "arrived"] and len(srv.world.events) == 2


def test_a_failing_command_is_rejected_with_its_reason_not_a_crash(monkeypatch):
    srv, bus = _server(), RecordingBus()

    def refuse(*args, **kw):
        raise ValueError("target inside shelf S3")

    monkeypatch.setattr(srv.world, "goto", refuse)
    srv._apply(_cmd("c2", x=5.0, y=5.0), bus)
    monkeypatch.setattr(srv.world, "goto", lambda *a, **k: 1 / 0)  # a bug in the world: still only a refusal
    srv._apply(_cmd("c3", x=5.0, y=5.0), bus)
    events = [m for _, m in bus.sent if isinstance(m, DriveEvent)]
    assert [(e.cmd_id, e.kind) for e in events] == [("c2", "rejected"), ("c3", "rejected")]
    assert events[0].detail == "target inside shelf S3" and events[1].detail == "internal error in the twin"


def test_the_command_memory_is_bounded(monkeypatch):
    monkeypatch.setattr(server_mod, "REMEMBERED_COMMANDS", 5)
    srv, bus = _server(), RecordingBus()
    for k in range(20):
        srv._apply(_cmd(f"c{k}", action="cancel"), bus)
    assert len(srv.applied) == 5 and len(srv.done_cmds) == 5
    assert ("R1", "c19") in srv.done_cmds and ("R1", "c0") not in srv.done_cmds


def test_the_record_carries_contacts_per_robot_hour(tmp_path):
    from tendernet.protocol.twinlog import read_record
    from tendernet.sim2d.server import write_record

    cfg = FleetConfig(name="t", robots=[RobotEntry(id=f"R{k}", start=(2.0 + 0.08 * k, 2.0), speed=1.5,
                                                   listen=f"tcp/127.0.0.1:{k + 1}") for k in range(2)],
                      twin=TwinSettings(listen="tcp/127.0.0.1:9", layout="open"))
    world = world_for(cfg)
    for _ in range(40):  # the two start touching
        world.step()
    write_record(tmp_path / "r.json", world, {rid: [] for rid in world.robots})
    rec = read_record(tmp_path / "r.json")
    assert rec.contacts == world.contacts >= 1
    assert rec.contacts_per_robot_hour == round(world.contacts / (2 * world.time / 3600.0), 3)
