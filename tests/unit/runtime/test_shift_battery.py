"""The shift's battery report: charging time from the twin's charge/charged events, the soc picture, the lines."""

from __future__ import annotations

from tendernet.agent.cli.shift import shift_lines
from tendernet.agent.runtime.shift import shift_report
from tendernet.agent.warehouse.shiftrun import ShiftRun
from tendernet.protocol.twinlog import RobotRecord, TwinEvent, TwinRecord
from tendernet.sim2d.replay import gantt, soc_plot


def _record(soc: bool) -> TwinRecord:
    events = [TwinEvent(t=0.0, robot="R1", kind="goto", cmd_id="g"),
              TwinEvent(t=10.0, robot="R1", kind="arrived", cmd_id="g"),
              TwinEvent(t=10.0, robot="R1", kind="charge", cmd_id="c", soc=0.4, charger=0),
              TwinEvent(t=40.0, robot="R1", kind="charged", cmd_id="c", soc=1.0),
              TwinEvent(t=40.0, robot="R1", kind="place", cmd_id="p", job_id="j", pieces=1, dwell_s=10.0),
              TwinEvent(t=50.0, robot="R1", kind="done", cmd_id="p", job_id="j")]
    return TwinRecord(layout="open", t_end=50.0, robots={"R1": RobotRecord(radius=0.45, start=(0.0, 0.0))},
                      trails={"R1": [(0.0, 0.0, 0.0), (50.0, 1.0, 0.0)]}, events=events,
                      soc={"R1": [(0.0, 0.5), (10.0, 0.4), (40.0, 1.0), (50.0, 0.98)]} if soc else {})


def test_charging_time_comes_from_charge_to_charged():
    rep = shift_report(_record(True).events, [], {"j": "o"}, {"o": 0.0}, ["R1"])
    u = rep.utilisation["R1"]
    assert (u.driving_s, u.charging_s, u.arm_s) == (10.0, 30.0, 10.0)


def test_the_soc_picture_is_drawn_with_a_battery_only(tmp_path):
    assert soc_plot(_record(False), tmp_path) is None
    path = soc_plot(_record(True), tmp_path, reserve=0.15, low=0.3)
    assert path is not None and path.name == "soc.png" and path.stat().st_size > 5000
    assert gantt(_record(True), tmp_path).exists()


def test_the_report_lines_name_energy_lowest_charge_and_charges():
    rep = shift_report(_record(True).events, [], {}, {}, ["R1"])
    res = ShiftRun(rep, 10.0, {"R1": 12.0}, 0, 0, 1.0, None, energy_used={"R1": 0.25}, soc_min={"R1": 0.4},
                   charges={"R1": 1})
    line = next(x for x in shift_lines(res) if "battery" in x)
    assert "25.0%" in line and "40.0%" in line and "charged 1 times" in line
    d = res.as_dict()
    assert d["energy_used"] == {"R1": 0.25} and d["soc_min"] == {"R1": 0.4} and d["charges"] == {"R1": 1}
    plain = ShiftRun(rep, 10.0, {"R1": 12.0}, 0, 0, 1.0, None)
    assert "energy_used" not in plain.as_dict() and not [x for x in shift_lines(plain) if "battery" in x]
