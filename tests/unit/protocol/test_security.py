"""A secured fleet's Zenoh settings from its fleet file's [tls] section (pure: no session opened)."""

from __future__ import annotations

from pathlib import Path

import pytest

from tendernet.protocol import security
from tendernet.protocol.fleet import FleetError, load_fleet

FLEET = '''name = "hall"
[tls]
dir = "pki"
clients = ["ops", "wms"]
[twin]
listen = "tls/10.0.0.9:7600"
[[robots]]
id = "a"
start = [0.0, 0.0]
listen = "tls/10.0.0.1:7501"
[[robots]]
id = "b"
start = [1.0, 0.0]
listen = "tls/10.0.0.2:7502"
'''


@pytest.fixture
def cfg(tmp_path):
    path = tmp_path / "fleet.toml"
    path.write_text(FLEET)
    return load_fleet(path)


def test_the_principals_are_robots_clients_and_the_twin(cfg):
    assert security.principals(cfg) == ["a", "b", "ops", "wms", "twin"]


def test_the_certificate_directory_is_relative_to_the_fleet_file(cfg, tmp_path):
    assert cfg.tls is not None and Path(cfg.tls.dir) == (tmp_path / "pki").resolve()


def test_each_principal_may_speak_only_under_its_own_keys(cfg):
    acl = security.access_control(cfg)
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    rules = {r["id"]: r for r in acl["rules"]}
    for p in security.principals(cfg):
        speak = rules[f"speak-{p}"]
        assert speak["key_exprs"] == [f"tn/hall/from/{p}/**"]
        assert speak["flows"] == ["ingress"] and speak["permission"] == "allow"
        assert set(speak["messages"]) == {"put", "delete", "reply", "liveliness_token"}
        subject = next(s for s in acl["subjects"] if s["id"] == f"cn-{p}")
        assert subject == {"id": f"cn-{p}", "cert_common_names": [p]}
        policy = next(q for q in acl["policies"] if q["subjects"] == [f"cn-{p}"])
        assert policy["rules"] == ["listen", "send", f"speak-{p}"]  # its own speak rule, nobody else's
    # nothing that speaks is allowed in on the whole fleet's keys
    for rule in acl["rules"]:
        if "ingress" in rule["flows"] and set(rule["messages"]) & {"put", "delete", "reply", "liveliness_token"}:
            assert rule["id"].startswith("speak-"), rule


def test_declarations_and_queries_go_both_ways_and_egress_is_allowed(cfg):
    rules = {r["id"]: r for r in security.access_control(cfg)["rules"]}
    assert set(rules["listen"]["messages"]) == {"declare_subscriber", "declare_queryable",
                                                "declare_liveliness_subscriber", "liveliness_query", "query"}
    assert rules["listen"]["flows"] == ["ingress", "egress"] and rules["listen"]["key_exprs"] == ["tn/hall/**"]
    assert rules["send"]["flows"] == ["egress"] and rules["send"]["key_exprs"] == ["tn/hall/**"]


def test_each_process_uses_its_own_certificate_with_mtls_and_name_checks(cfg):
    for p in security.principals(cfg):
        s = security.zenoh_security(cfg, p)
        assert s is not None and s["transport/link/protocols"] == ["tls"]
        tls = s["transport/link/tls"]
        d = Path(cfg.tls.dir)
        assert tls["root_ca_certificate"] == str(d / "ca.pem")
        assert tls["listen_certificate"] == tls["connect_certificate"] == str(d / f"{p}.pem")
        assert tls["listen_private_key"] == tls["connect_private_key"] == str(d / f"{p}.key")
        assert tls["enable_mtls"] is True and tls["verify_name_on_connect"] is True
        assert s["access_control"] == security.access_control(cfg)  # one ACL for the whole fleet


def test_endpoints_of_each_process(cfg):
    assert security.endpoints_of(cfg, "a") == (["tls/10.0.0.1:7501"], ["tls/10.0.0.2:7502", "tls/10.0.0.9:7600"])
    assert security.endpoints_of(cfg, "twin") == (["tls/10.0.0.9:7600"], ["tls/10.0.0.1:7501", "tls/10.0.0.2:7502"])
    assert security.endpoints_of(cfg, "ops")[0] == []


def test_clients_default_to_the_first_and_strangers_are_refused(cfg):
    assert security.default_client(cfg) == "ops"
    with pytest.raises(FleetError, match="'mallory' is not a principal of fleet 'hall'"):
        security.zenoh_security(cfg, "mallory")


def test_without_tls_nothing_changes(tmp_path):
    path = tmp_path / "plain.toml"
    path.write_text('name = "p"\n[[robots]]\nid = "a"\nstart = [0, 0]\nlisten = "tcp/127.0.0.1:7501"\n')
    plain = load_fleet(path)
    assert plain.tls is None and security.zenoh_security(plain, "a") is None
    assert security.default_client(plain) == "feeder"


def test_nested_makes_the_json5_document():
    assert security.nested({"a/b": 1, "a/c": [2], "d": "x"}) == {"a": {"b": 1, "c": [2]}, "d": "x"}


@pytest.mark.parametrize("change, needle", [
    (('listen = "tls/10.0.0.2:7502"', 'listen = "tcp/10.0.0.2:7502"'),
     "with [tls], every endpoint is tls/HOST:PORT, not 'tcp/10.0.0.2:7502' - at `$.robots[1].listen`"),
    (('listen = "tls/10.0.0.9:7600"', 'listen = "tcp/10.0.0.9:7600"'), "- at `$.twin.listen`"),
    (('clients = ["ops", "wms"]', 'clients = ["ops", "a"]'), "client 'a' is a robot's id"),
    (('clients = ["ops", "wms"]', 'clients = ["twin"]'), "client 'twin' is the twin's name"),
    (('clients = ["ops", "wms"]', 'clients = ["ops", "ops"]'), "client 'ops' is listed twice"),
    (('clients = ["ops", "wms"]', 'clients = ["o p"]'), "$.tls.clients[0]"),
    (('dir = "pki"', 'directory = "pki"'), "unknown key `directory` - at `$.tls.directory`"),
    (('id = "a"', 'id = "twin"'), "robot id 'twin' is the twin's certificate name"),
])
def test_a_bad_tls_section_is_one_line_naming_its_path(tmp_path, change, needle):
    path = tmp_path / "fleet.toml"
    path.write_text(FLEET.replace(*change))
    with pytest.raises(FleetError) as info:
        load_fleet(path)
    assert needle in str(info.value) and "\n" not in str(info.value)
