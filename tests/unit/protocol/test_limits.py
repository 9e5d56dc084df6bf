"""Documented limits on every input (docs/instance-format.md, "Limits"): each bad file is one line, exit 2.

Every case goes through the real command line (``main([...])``), so what is tested is what
a user sees: one line on stderr naming the file and the JSON path, status 2, no traceback,
and nothing allocated or computed before the refusal.
"""

from __future__ import annotations

import json
import socket
from pathlib import Path

import msgspec
import pytest

from tendernet.protocol import instance as instance_format
from tendernet.protocol.fleet import FleetError, load_fleet
from tendernet.protocol.messages import MAX_JOBS, JobSpec, Order, WireError, decode, encode
from tests.cli import one_line_error as _one_line_error

ROBOT = {"id": "R1", "start": [0, 0], "speed": 0.5, "capabilities": {"move": 1}}
TASK = {"id": "a", "at": [1, 1], "requires": {"move": 1}}



def _instance(tmp_path: Path, robots=None, tasks=None, **extra) -> str:
    doc = {"name": "t", "robots": robots or [ROBOT], "tasks": [TASK] if tasks is None else tasks, **extra}
    path = tmp_path / "inst.json"
    path.write_text(json.dumps(doc))
    return str(path)


def _plan_error(capsys, tmp_path, **kw) -> str:
    path = _instance(tmp_path, **kw)
    line = _one_line_error(capsys, "plan", path)
    assert path in line
    return line


# --- instance files -----------------------------------------------------------------------

def test_a_wave_of_2_to_the_63_is_one_line(capsys, tmp_path):
    line = _plan_error(capsys, tmp_path, tasks=[{**TASK, "wave": 2**63}])
    assert "at `$.tasks[0].wave`" in line


def test_a_million_tasks_are_refused_before_anything_is_allocated(capsys, tmp_path):
    """It asked numpy for a 14.6 TiB distance matrix; now the list's length fails while parsing."""
    tasks = ",".join(f'{{"id":"{k}","at":[1,2]}}' for k in range(10**6))
    path = tmp_path / "million.json"
    path.write_text(f'{{"name":"t","robots":[{json.dumps(ROBOT)}],"tasks":[{tasks}]}}')
    line = _one_line_error(capsys, "plan", str(path))
    assert "at `$.tasks`" in line and str(MAX_JOBS) in line


def test_more_tasks_than_an_order_can_carry_are_refused(capsys, tmp_path):
    tasks = [{"id": str(k), "at": [k % 100, k // 100]} for k in range(MAX_JOBS + 1)]
    assert "at `$.tasks`" in _plan_error(capsys, tmp_path, tasks=tasks)


def test_more_robots_than_the_limit_are_refused(capsys, tmp_path):
    robots = [{**ROBOT, "id": f"R{k}"} for k in range(instance_format.MAX_ROBOTS + 1)]
    assert "at `$.robots`" in _plan_error(capsys, tmp_path, robots=robots)


def test_a_coordinate_of_1e308_is_one_line(capsys, tmp_path):
    assert "at `$.tasks[0].at[0]`" in _plan_error(capsys, tmp_path, tasks=[{**TASK, "at": [1e308, 0]}])


def test_a_start_beyond_the_floor_limit_is_one_line(capsys, tmp_path):
    line = _plan_error(capsys, tmp_path, robots=[{**ROBOT, "start": [0, -2e6]}])
    assert "at `$.robots[0].start[1]`" in line


def test_a_speed_of_5e_324_is_one_line(capsys, tmp_path):
    assert "at `$.robots[0].speed`" in _plan_error(capsys, tmp_path, robots=[{**ROBOT, "speed": 5e-324}])


def test_a_speed_above_100_m_per_s_is_one_line(capsys, tmp_path):
    assert "at `$.robots[0].speed`" in _plan_error(capsys, tmp_path, robots=[{**ROBOT, "speed": 1e9}])


def test_a_service_time_over_a_day_is_one_line(capsys, tmp_path):
    line = _plan_error(capsys, tmp_path, tasks=[{**TASK, "service_s": 86_401}])
    assert "at `$.tasks[0].service_s`" in line


def test_a_capability_above_the_limit_is_one_line(capsys, tmp_path):
    line = _plan_error(capsys, tmp_path, robots=[{**ROBOT, "capabilities": {"move": 1e7}}])
    assert "at `$.robots[0].capabilities" in line


def test_a_requirement_above_the_limit_is_one_line(capsys, tmp_path):
    line = _plan_error(capsys, tmp_path, tasks=[{**TASK, "requires": {"move": 1e7}}])
    assert "at `$.tasks[0].requires" in line


def test_too_many_capabilities_are_one_line(capsys, tmp_path):
    caps = {f"c{k}": 1 for k in range(65)}
    assert "at `$.robots[0].capabilities`" in _plan_error(capsys, tmp_path, robots=[{**ROBOT, "capabilities": caps}])


def test_too_many_requirements_are_one_line(capsys, tmp_path):
    req = {f"c{k}": 1 for k in range(65)}
    assert "at `$.tasks[0].requires`" in _plan_error(capsys, tmp_path, tasks=[{**TASK, "requires": req}])


def test_an_instance_at_every_limit_loads():
    """The limits are inclusive where documented so: a file exactly at them is accepted."""
    caps = {f"c{k}": 1e6 for k in range(64)}
    doc = {"name": "edge", "robots": [{"id": "R", "start": [-1e6, 1e6], "speed": 100, "capabilities": caps}],
           "tasks": [{"id": "a", "at": [1e6, -1e6], "requires": caps, "wave": 10**6, "service_s": 86_400}]}
    inst = instance_format.decode_instance(json.dumps(doc).encode())
    assert inst.tasks[0].wave == 10**6


# --- the wire refuses what the instance format refuses ------------------------------------

def _order_with(**job) -> bytes:
    spec = {"job_id": "j", "at": [1.0, 1.0], **job}
    return msgspec.msgpack.encode({"type": "order", "v": 1, "sender": "f", "msg_id": "m", "order_id": "o",
                                   "jobs": [spec]})


@pytest.mark.parametrize("job, what", [
    ({"at": [1e308, 0.0]}, "coordinate"),
    ({"at": [0.0, -2e6]}, "coordinate"),
    ({"requires": {"move": 1e7}}, "requirement"),
    ({"service_s": 1e9}, "service time"),
])
def test_an_order_the_instance_format_refuses_is_refused_on_the_wire(job, what):
    with pytest.raises(WireError):
        decode(_order_with(**job))


def test_an_order_at_the_instance_limits_decodes():
    job = JobSpec(job_id="j", at=(1e6, -1e6), requires={"move": 1e6}, service_s=86_400)
    msg = decode(encode(Order(sender="f", msg_id="m", order_id="o", jobs=[job])))
    assert msg.jobs[0].at == (1e6, -1e6)


# --- fleet files --------------------------------------------------------------------------

def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _fleet(tmp_path: Path, robot: str, listen: str | None = None) -> str:
    listen = listen or f"tcp/127.0.0.1:{_free_port()}"
    path = tmp_path / "fleet.toml"
    path.write_text(f'name = "x"\n[[robots]]\nid = "r"\nlisten = "{listen}"\n{robot}\n')
    return str(path)


def _fleet_error(capsys, path: str) -> str:
    line = _one_line_error(capsys, "agent", "--robot", "r", "--config", path, "--max-s", "0.1")
    assert path in line
    return line


def test_a_nan_start_in_a_fleet_file_is_one_line(capsys, tmp_path):
    assert "at `$.robots[0].start[0]`" in _fleet_error(capsys, _fleet(tmp_path, "start = [nan, 0.0]"))


def test_an_infinite_capability_in_a_fleet_file_is_one_line(capsys, tmp_path):
    line = _fleet_error(capsys, _fleet(tmp_path, "start = [0.0, 0.0]\ncapabilities = { move = inf }"))
    assert "at `$.robots[0].capabilities" in line


def test_a_nan_speed_in_a_fleet_file_is_one_line(capsys, tmp_path):
    assert "at `$.robots[0].speed`" in _fleet_error(capsys, _fleet(tmp_path, "start = [0.0, 0.0]\nspeed = nan"))


def test_a_fleet_start_beyond_the_floor_limit_is_one_line(capsys, tmp_path):
    assert "at `$.robots[0].start[0]`" in _fleet_error(capsys, _fleet(tmp_path, "start = [1e9, 0.0]"))


def test_too_many_capabilities_in_a_fleet_file_are_one_line(capsys, tmp_path):
    caps = ", ".join(f"c{k} = 1" for k in range(65))
    line = _fleet_error(capsys, _fleet(tmp_path, f"start = [0.0, 0.0]\ncapabilities = {{ {caps} }}"))
    assert "at `$.robots[0].capabilities`" in line


def test_a_port_out_of_range_is_one_line_naming_the_path(capsys, tmp_path):
    line = _fleet_error(capsys, _fleet(tmp_path, "start = [0.0, 0.0]", "tcp/127.0.0.1:99999"))
    assert "at `$.robots[0].listen`" in line and "1..65535" in line


def test_port_zero_is_one_line_naming_the_path(capsys, tmp_path):
    line = _fleet_error(capsys, _fleet(tmp_path, "start = [0.0, 0.0]", "tcp/127.0.0.1:0"))
    assert "at `$.robots[0].listen`" in line


def test_an_address_with_spaces_is_one_line_naming_the_path(capsys, tmp_path):
    line = _fleet_error(capsys, _fleet(tmp_path, "start = [0.0, 0.0]", "tcp/not an address:80"))
    assert "at `$.robots[0].listen`" in line


def test_a_bad_connect_endpoint_names_its_path(tmp_path):
    path = Path(_fleet(tmp_path, 'start = [0.0, 0.0]\n[zenoh]\nconnect = ["tcp/127.0.0.1:70000"]'))
    with pytest.raises(FleetError, match=r"at `\$\.zenoh\.connect\[0\]`"):
        load_fleet(path)


def test_a_bad_twin_endpoint_names_its_path(tmp_path):
    path = Path(_fleet(tmp_path, 'start = [0.0, 0.0]\n[twin]\nlisten = "tcp/127.0.0.1:65536"'))
    with pytest.raises(FleetError, match=r"at `\$\.twin\.listen`"):
        load_fleet(path)


@pytest.mark.parametrize("endpoint", ["tcp/127.0.0.1:7447", "tcp/localhost:1", "udp/127.0.0.1:65535",
                                      "tcp/[::1]:7447", "tls/robot-1.lab:7447"])
def test_good_endpoints_load(tmp_path, endpoint):
    assert load_fleet(_fleet(tmp_path, "start = [0.0, 0.0]", endpoint)).robots[0].listen == endpoint


def test_more_robots_than_the_limit_in_a_fleet_file_are_one_line(tmp_path):
    from tendernet.protocol.fleet import MAX_ROBOTS

    entries = "".join(f'[[robots]]\nid = "r{k}"\nstart = [0.0, 0.0]\nlisten = "tcp/127.0.0.1:{1000 + k}"\n'
                      for k in range(MAX_ROBOTS + 1))
    path = tmp_path / "big.toml"
    path.write_text(f'name = "x"\n{entries}')
    with pytest.raises(FleetError, match=r"at `\$\.robots`"):
        load_fleet(path)


def test_a_garbage_zenoh_config_is_one_line(capsys, tmp_path):
    cfg = tmp_path / "zenoh.json5"
    cfg.write_text("{ this is : not [ json5")
    path = tmp_path / "fleet.toml"
    path.write_text(f'name = "x"\n[zenoh]\nconfig_file = "{cfg}"\n[[robots]]\nid = "r"\nstart = [0.0, 0.0]\n'
                    f'listen = "tcp/127.0.0.1:{_free_port()}"\n')
    line = _one_line_error(capsys, "agent", "--robot", "r", "--config", str(path), "--max-s", "0.1")
    assert "zenoh.json5" in line


# --- ids that become file names -----------------------------------------------------------

def test_a_robot_id_with_a_slash_is_refused_where_the_fleet_file_is_loaded(capsys, tmp_path):
    """Logs (``<dir>/<id>.log``) and journals (``<id>.journal.json``) are named by robot id."""
    path = tmp_path / "fleet.toml"
    path.write_text(f'name = "x"\n[[robots]]\nid = "R/1"\nstart = [0.0, 0.0]\n'
                    f'listen = "tcp/127.0.0.1:{_free_port()}"\n')
    line = _one_line_error(capsys, "up", str(path), "--logs", str(tmp_path / "logs"))
    assert "at `$.robots[0].id`" in line
    assert not (tmp_path / "logs").exists()


def test_a_fleet_name_with_a_slash_is_refused_by_the_fleet_file(capsys, tmp_path):
    """``.tendernet/<fleet>/`` is named by the fleet's name."""
    path = tmp_path / "fleet.toml"
    path.write_text(f'name = "../x"\n[[robots]]\nid = "r"\nstart = [0.0, 0.0]\n'
                    f'listen = "tcp/127.0.0.1:{_free_port()}"\n')
    assert "at `$.name`" in _one_line_error(capsys, "up", str(path))


@pytest.mark.parametrize("command", [("status",), ("logs",), ("order", "paper-fig10"), ("world",),
                                     ("agent", "--robot", "r")])
def test_a_fleet_flag_that_is_no_id_is_refused_before_any_path_is_built(capsys, monkeypatch, tmp_path, command):
    """``--fleet NAME`` becomes ``.tendernet/NAME/``: ``../elsewhere`` must not reach the file system."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "elsewhere" / "logs").mkdir(parents=True)
    (tmp_path / "elsewhere" / "logs" / "a.log").write_text("not yours\n")
    line = _one_line_error(capsys, *command, "--fleet", "../elsewhere")
    assert "--fleet" in line


def test_an_instance_robot_id_with_a_slash_is_refused(capsys, tmp_path):
    """`negotiate` and `run` name each agent's log after the instance's robot ids."""
    line = _one_line_error(capsys, "negotiate", _instance(tmp_path, robots=[{**ROBOT, "id": "R/1"}]))
    assert "at `$.robots[0].id`" in line
