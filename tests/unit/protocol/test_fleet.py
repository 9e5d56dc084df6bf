"""The fleet file loader: the shipped files load; every mistake is one FleetError line naming its path."""

from __future__ import annotations

from pathlib import Path

import pytest

from tendernet.protocol.fleet import FleetError, load_fleet

FLEETS = sorted((Path(__file__).resolve().parents[3] / "deploy" / "fleets").glob("*.toml"))

BASE = '''name = "f"
[[robots]]
id = "a"
start = [0.0, 0.0]
listen = "tcp/127.0.0.1:7501"
'''
SECOND = '''[[robots]]
id = "b"
start = [1.0, 0.0]
listen = "tcp/127.0.0.1:7502"
'''


def test_there_are_shipped_fleets():
    assert len(FLEETS) >= 3, FLEETS


@pytest.mark.parametrize("path", FLEETS, ids=lambda p: p.name)
def test_every_shipped_fleet_file_loads(path):
    cfg = load_fleet(path)
    assert cfg.robots and len({r.id for r in cfg.robots}) == len(cfg.robots)
    for r in cfg.robots:
        assert cfg.driver_of(r.id).kind in ("twin", "none") or ":" in cfg.driver_of(r.id).kind


def write(tmp_path, text: str, name: str = "fleet.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def fails(path: Path) -> str:
    with pytest.raises(FleetError) as info:
        load_fleet(path)
    msg = str(info.value)
    assert "\n" not in msg and str(path) in msg, msg
    return msg


def test_a_good_small_file_loads(tmp_path):
    cfg = load_fleet(write(tmp_path, BASE + SECOND))
    assert [r.id for r in cfg.robots] == ["a", "b"] and cfg.driver_of("a").kind == "none"


@pytest.mark.parametrize(
    ("text", "where"),
    [
        (BASE + SECOND.replace('"b"', '"a"'), "$.robots[1].id"),
        (BASE.replace('id = "a"', 'id = "a/b"'), "$.robots[0].id"),
        (BASE.replace('"tcp/127.0.0.1:7501"', '"127.0.0.1"'), "$.robots[0].listen"),
        (BASE + '[driver]\nkind = "twin"\n', "$.driver.kind"),
        (BASE.replace('listen = ', 'driver = { kind = "twin" }\nlisten = '), "$.robots[0].driver.kind"),
        (BASE + '[driver]\nkind = "not a driver"\n', "$.driver.kind"),
        (BASE + '[driver]\nkind = "pkg.mod"\n', "$.driver.kind"),
    ],
    ids=["duplicate-robot", "bad-id", "bad-endpoint",
         "twin-without-twin", "robot-twin-without-twin", "bad-driver-name", "driver-without-class"],
)
def test_mistakes_name_their_path(tmp_path, text, where):
    msg = fails(write(tmp_path, text))
    assert f"`{where}`" in msg, msg


UNKNOWN = [
    (BASE.replace("start = [0.0, 0.0]", "start = [0.0, 0.0]\nspeeed = 2.0"), "$.robots[0]", "speeed"),
    (BASE + SECOND.replace("start = [1.0, 0.0]", "start = [1.0, 0.0]\nspeeed = 2.0"), "$.robots[1]", "speeed"),
    (BASE + "[timing]\nbid_deadline = 1.0\n", "$.timing", "bid_deadline"),
    ("colour = 1\n" + BASE, "$", "colour"),  # top level
]


@pytest.mark.parametrize(("text", "where", "key"), UNKNOWN, ids=["robot0", "robot1", "timing", "top"])
def test_an_unknown_key_names_its_own_path(tmp_path, text, where, key):
    msg = fails(write(tmp_path, text))
    assert f"unknown key `{key}` - at `{where}.{key}`" in msg, msg


def test_a_duplicate_robot_is_named(tmp_path):
    assert "duplicate robot id 'a'" in fails(write(tmp_path, BASE + SECOND.replace('"b"', '"a"')))


def test_twin_driver_with_a_twin_endpoint_loads(tmp_path):
    cfg = load_fleet(write(tmp_path, BASE + '[twin]\nlisten = "tcp/127.0.0.1:7600"\n'))
    assert cfg.driver_of("a").kind == "twin"


def test_unreadable_files_are_one_line(tmp_path):
    assert "cannot read" in fails(tmp_path / "missing.toml")
    assert "cannot read" in fails(tmp_path)  # a folder
    fails(write(tmp_path, "name = \n[[robots", "broken.toml"))  # not TOML
    fails(write(tmp_path, '{"name": "f", "robots": [}', "broken.json"))  # not JSON
    deep = write(tmp_path, '{"name": "f", "robots": [], "driver": {"options": {"x": ' + "[" * 5000
                 + "]" * 5000 + "}}}", "deep.json")
    fails(deep)


def test_a_typo_in_the_credit_section_is_an_error_not_a_default(tmp_path):
    msg = fails(write(tmp_path, BASE + "[credit]\nalhpa = 0.9\n"))
    assert "unknown key `alhpa` - at `$.credit.alhpa`" in msg


def test_a_relative_zenoh_config_is_relative_to_the_fleet_file(tmp_path):
    (tmp_path / "site").mkdir()
    path = write(tmp_path / "site", BASE.replace('name = "f"', 'name = "f"\n[zenoh]\nconfig_file = "zenoh.json5"'))
    cfg = load_fleet(path)
    assert cfg.zenoh.config_file == str((tmp_path / "site" / "zenoh.json5").resolve())


def test_the_driver_factory_builds_plugins_and_names_every_failure(tmp_path):
    import socket

    from tendernet.agent.drivers.factory import make_driver
    from tendernet.agent.drivers.jsonline import JsonLineDriver
    from tendernet.protocol.fleet import DriverSettings
    from tests.fakes import FakeNetwork

    cfg = load_fleet(write(tmp_path, BASE))
    bus = FakeNetwork().bus("a")
    with socket.socket() as bridge:  # a listening bridge: the driver connects
        bridge.bind(("127.0.0.1", 0))
        bridge.listen(1)
        ok = DriverSettings(kind="tendernet.agent.drivers.jsonline:JsonLineDriver",
                            options={"host": "127.0.0.1", "port": bridge.getsockname()[1]})
        driver = make_driver(ok, bus, cfg, "a")
        assert isinstance(driver, JsonLineDriver) and driver.robot == "a"
        driver.close()
    assert make_driver(DriverSettings(kind="none"), bus, cfg, "a") is None
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        closed_port = s.getsockname()[1]  # nothing listens here once closed
    cases = {
        "tendernet.agent.drivers.jsonline:JsonLineDriver": ("could not start", {"port": closed_port}),
        "tendernet.no_such_module:Driver": ("cannot import tendernet.no_such_module", {}),
        "tendernet.agent.drivers.jsonline:NoSuchClass": ("has no class NoSuchClass", {}),
        "collections:OrderedDict": ("does not implement the Driver protocol", {}),
        "tendernet.agent.drivers.base:DriverState": ("constructor refused", {}),
    }
    for kind, (needle, options) in cases.items():
        with pytest.raises(FleetError, match=needle) as info:
            make_driver(DriverSettings(kind=kind, options=options), bus, cfg, "a")
        assert "robot a" in str(info.value) and "\n" not in str(info.value)
