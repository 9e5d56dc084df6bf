"""The twin server with a battery: charge commands, soc on the wire, soc samples in the record."""

from __future__ import annotations

from tendernet.protocol.energy import BatterySettings
from tendernet.protocol.fleet import FleetConfig, RobotEntry, TwinSettings
from tendernet.protocol.messages import DriveCommand, DriveEvent, DriveState
from tendernet.protocol.twinlog import read_record
from tendernet.sim2d.server import TwinServer, world_for, write_record
from tests.unit.sim2d.test_twin_server import RecordingBus


def _server(battery: BatterySettings | None) -> TwinServer:
    robots = [RobotEntry(id="R1", start=(16.5, 39.5), speed=1.5, listen="tcp/127.0.0.1:1"),
              RobotEntry(id="R2", start=(30.0, 36.0), speed=1.5, listen="tcp/127.0.0.1:3")]
    cfg = FleetConfig(name="t", robots=robots, twin=TwinSettings(listen="tcp/127.0.0.1:2", layout="paper-warehouse"),
                      battery=battery)
    return TwinServer(cfg, world_for(cfg), speedup=10.0)


def _cmd(robot: str, cmd_id: str, action: str) -> DriveCommand:
    return DriveCommand(sender=robot, msg_id=cmd_id, robot=robot, cmd_id=cmd_id, action=action)


def test_charge_at_a_charger_completes_done_elsewhere_rejected_and_soc_is_published(tmp_path):
    srv, bus = _server(BatterySettings(initial=0.5, charge_per_h=360.0)), RecordingBus()  # full in 5 s
    srv._apply(_cmd("R1", "c1", "charge"), bus)
    srv._apply(_cmd("R2", "c2", "charge"), bus)  # not at a charger
    srv._advance(8.0, bus)
    srv._publish_states(bus)
    events = {m.cmd_id: m for _, m in bus.sent if isinstance(m, DriveEvent)}
    assert events["c1"].kind == "done" and events["c2"].kind == "rejected" and "charger" in events["c2"].detail
    states = {m.robot: m for _, m in bus.sent if isinstance(m, DriveState)}
    assert states["R1"].soc is not None and states["R1"].soc > 0.99 and states["R2"].soc < 0.5
    write_record(tmp_path / "r.json", srv.world, srv.trails, srv.socs)
    rec = read_record(tmp_path / "r.json")
    assert len(rec.soc["R1"]) >= 10 and rec.soc["R1"][-1][1] > rec.soc["R1"][0][1]
    assert set(rec.energy_used) == {"R1", "R2"} and rec.soc_min["R2"] < 0.5


def test_without_a_battery_no_soc_and_charge_is_rejected():
    srv, bus = _server(None), RecordingBus()
    srv._apply(_cmd("R1", "c1", "charge"), bus)
    srv._publish_states(bus)
    assert [m.kind for _, m in bus.sent if isinstance(m, DriveEvent)] == ["rejected"]
    assert all(m.soc is None for _, m in bus.sent if isinstance(m, DriveState))
