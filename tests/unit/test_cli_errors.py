"""Zenoh, fleet-file and flag mistakes end in one line, exit 2, never a traceback."""

from __future__ import annotations

import socket

import pytest

from tendernet.agent.cli import main
from tests.cli import one_line_error as _one_line_error


def _fleet_file(tmp_path, port: int, extra: str = "") -> str:
    path = tmp_path / "fleet.toml"
    path.write_text(f'name = "x"\n{extra}\n[[robots]]\nid = "r"\nstart = [0, 0]\nlisten = "tcp/127.0.0.1:{port}"\n')
    return str(path)


def test_an_unreadable_zenoh_config_is_one_line(capsys, tmp_path):
    fleet = _fleet_file(tmp_path, 1, f'[zenoh]\nconfig_file = "{tmp_path / "missing.json5"}"')
    line = _one_line_error(capsys, "agent", "--robot", "r", "--config", fleet, "--max-s", "0.1")
    assert "missing.json5" in line and "unreadable" in line


def test_a_port_in_use_is_one_line(capsys, tmp_path):
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        fleet = _fleet_file(tmp_path, s.getsockname()[1])
        line = _one_line_error(capsys, "agent", "--robot", "r", "--config", fleet, "--max-s", "0.1")
    assert "Address already in use" in line


def test_a_bad_endpoint_in_the_fleet_file_names_its_path(capsys, tmp_path):
    path = tmp_path / "fleet.toml"
    path.write_text('name = "x"\n[[robots]]\nid = "r"\nstart = [0, 0]\nlisten = "127.0.0.1:7000"\n')
    line = _one_line_error(capsys, "status", "--config", str(path))
    assert "$.robots[0].listen" in line


@pytest.mark.parametrize("args, needle", [
    (("world", "--fleet", "nowhere"), "no running fleet 'nowhere'"),
    (("status", "--fleet", "nowhere"), "no running fleet 'nowhere'"),
    (("agent", "--robot", "ghost", "--fleet", "nowhere"), "no running fleet 'nowhere'"),
    (("frobnicate",), "No such command"),
    (("run", "paper-fig10", "--speedup", "0"), "--speedup"),
    (("run", "paper-fig10", "--layout", "nope"), "nope"),
])
def test_flags_mean_one_thing(capsys, args, needle):
    assert needle in _one_line_error(capsys, *args)


def test_the_fleet_name_can_come_from_the_environment(capsys, monkeypatch):
    monkeypatch.setenv("TENDERNET_FLEET", "from-env")
    assert "no running fleet 'from-env'" in _one_line_error(capsys, "status")
    assert "no running fleet 'flag'" in _one_line_error(capsys, "status", "--fleet", "flag")  # flag > environment


def test_no_arguments_prints_the_help(capsys):
    assert main([]) == 0
    assert "Usage: tendernet" in capsys.readouterr().out


def test_a_config_flag_beats_the_environment_s_fleet_name(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("TENDERNET_FLEET", "some-other-fleet")
    fleet = _fleet_file(tmp_path, 1)
    from tendernet.agent.cli.app import fleet_config

    assert fleet_config("some-other-fleet", __import__("pathlib").Path(fleet)).name == "x"


def test_a_failed_run_is_one_line_and_status_1(capsys, monkeypatch, tmp_path):
    """`up` (and every command) ends a failed run in one line: an agent that died, a wave that timed out."""
    from tendernet.agent.runtime import fleetctl
    from tendernet.agent.runtime.procs import NegotiationError

    def dies(*args, **kw):
        raise NegotiationError("a process died: R1 (status 2, see R1.log)")

    monkeypatch.setattr(fleetctl, "run_up", dies)
    code = main(["up", _fleet_file(tmp_path, 1)])
    err = capsys.readouterr().err
    assert code == 1 and err.strip() == "tendernet: failed: a process died: R1 (status 2, see R1.log)"


def test_bench_twin_names_the_bad_flag(capsys):
    assert "--sim-s" in _one_line_error(capsys, "bench-twin", "--sim-s", "-1")


def test_an_id_the_wire_cannot_carry_is_explained_in_words(capsys, tmp_path):
    path = tmp_path / "i.json"
    path.write_text('{"name": "x", "robots": [{"id": "r", "start": [0, 0]}], "tasks": [{"id": "job 1", "at": [1, 1]}]}')
    line = _one_line_error(capsys, "plan", str(path))
    assert "not an id" in line and "`$.tasks[0].id`" in line and "regex" not in line
