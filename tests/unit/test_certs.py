"""`tendernet certs`: the fleet CA, certificates with CN = name and SANs per host, the check; errors one line."""

from __future__ import annotations

import datetime as dt
import ipaddress
import stat
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID

from tendernet.agent import certs
from tendernet.agent.cli import main
from tendernet.protocol.fleet import load_fleet
from tests.cli import one_line_error


def _cert(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


@pytest.fixture
def ca_dir(tmp_path):
    certs.init_ca(tmp_path / "certs", "hall")
    return tmp_path / "certs"


def test_the_ca_is_a_ca_and_its_key_is_private(ca_dir):
    ca = _cert(ca_dir / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    assert ca.issuer == ca.subject and "hall" in certs.common_name(ca)
    assert stat.S_IMODE((ca_dir / "ca.key").stat().st_mode) == 0o600


def test_a_robot_certificate_names_the_robot_and_its_hosts(ca_dir):
    made = certs.issue(ca_dir, "cr5-01", ["10.0.0.11", "cr5-01.hall.example", "[fd00::11]"])
    cert = _cert(made.cert)
    assert certs.common_name(cert) == "cr5-01"
    assert certs.sans_of(cert) == [ipaddress.ip_address("10.0.0.11"), ipaddress.ip_address("fd00::11"),
                                   "cr5-01.hall.example"]
    san = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert san.get_values_for_type(x509.IPAddress) and san.get_values_for_type(x509.DNSName)  # IPs as IP SANs
    usages = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    assert set(usages) == {ExtendedKeyUsageOID.SERVER_AUTH, ExtendedKeyUsageOID.CLIENT_AUTH}
    assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    cert.verify_directly_issued_by(_cert(ca_dir / "ca.pem"))
    assert stat.S_IMODE(made.key.stat().st_mode) == 0o600
    assert cert.not_valid_before_utc < dt.datetime.now(dt.UTC) < cert.not_valid_after_utc


def test_a_client_certificate_only_dials(ca_dir):
    cert = _cert(certs.issue(ca_dir, "ops", [], client=True).cert)
    assert certs.sans_of(cert) == []
    assert list(cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value) == [
        ExtendedKeyUsageOID.CLIENT_AUTH]


@pytest.mark.parametrize("host", ["tls/10.0.0.1:7447", "10.0.0.1:7447", "not a host", "-bad.example", "1.2.3.456", ""])
def test_bad_hosts_are_refused(host):
    with pytest.raises(certs.CertError, match="not a host address or DNS name"):
        certs.parse_host(host)


def _fleet(tmp_path, hosts=("127.0.0.11", "127.0.0.12")) -> Path:
    lines = ['name = "hall"', "[tls]", 'clients = ["ops"]']
    for k, h in enumerate(hosts):
        lines += ["[[robots]]", f'id = "r{k + 1}"', "start = [0, 0]", f'listen = "tls/{h}:{7501 + k}"']
    path = tmp_path / "fleet.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _issue_all(ca_dir):
    certs.issue(ca_dir, "r1", ["127.0.0.11"])
    certs.issue(ca_dir, "r2", ["127.0.0.12"])
    certs.issue(ca_dir, "ops", [], client=True)


def test_check_passes_a_fleet_issued_as_documented(tmp_path, ca_dir):
    _issue_all(ca_dir)
    assert certs.check(load_fleet(_fleet(tmp_path))) == []


def test_check_names_every_problem_on_its_own_line(tmp_path, ca_dir):
    _issue_all(ca_dir)
    certs.issue(ca_dir, "r2", ["127.0.0.99"], force=True)  # not the host it listens on
    (ca_dir / "ops.key").chmod(0o644)
    other = tmp_path / "other"
    certs.init_ca(other, "hall")
    certs.issue(other, "r1", ["127.0.0.11"])
    (ca_dir / "r1.pem").write_bytes((other / "r1.pem").read_bytes())  # another CA's; its key does not match
    problems = certs.check(load_fleet(_fleet(tmp_path)))
    assert len(problems) == 4 and all("\n" not in p for p in problems), problems
    assert "r1.pem: not signed by this fleet's CA" in problems[0]
    assert "r1.key: does not match" in problems[1]
    assert "r2.pem: no subjectAltName for 127.0.0.12" in problems[2] and "127.0.0.99" in problems[2]
    assert "ops.key: readable by others" in problems[3]


def test_check_finds_missing_expired_and_misnamed_certificates(tmp_path, ca_dir):
    certs.issue(ca_dir, "r1", ["127.0.0.11"], days=1)
    (ca_dir / "r2.pem").write_bytes((ca_dir / "r1.pem").read_bytes())  # r1's certificate under r2's name
    (ca_dir / "r2.key").write_bytes((ca_dir / "r1.key").read_bytes())
    (ca_dir / "r2.key").chmod(0o600)
    problems = certs.check(load_fleet(_fleet(tmp_path)), now=dt.datetime.now(dt.UTC) + dt.timedelta(days=2))
    assert any("r1.pem: not valid now" in p for p in problems), problems
    assert any("r2.pem: its common name is 'r1', not 'r2'" in p for p in problems), problems
    assert any("ops.pem: missing (`tendernet certs issue ops --client`)" in p for p in problems), problems


@pytest.mark.parametrize("args, needle", [
    (("certs", "issue", "r 1", "--host", "10.0.0.1"), "not a tendernet id"),
    (("certs", "issue", "r1", "--host", "tls/10.0.0.1:7447"), "give the address only, not an endpoint"),
    (("certs", "issue", "r1"), "give --host ADDR"),
    (("certs", "issue", "r1", "--host", "10.0.0.1", "--dir", "nowhere"), "no fleet CA in nowhere"),
    (("certs", "init", "--fleet", "a/b"), "not a tendernet id"),
])
def test_cli_mistakes_are_one_line(capsys, tmp_path, monkeypatch, args, needle):
    monkeypatch.chdir(tmp_path)
    assert needle in one_line_error(capsys, *args)


def test_cli_never_overwrites_without_force(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["certs", "init", "--fleet", "hall"]) == 0
    assert "certs/ca.pem exists (--force replaces it)" in one_line_error(capsys, "certs", "init", "--fleet", "hall")
    assert main(["certs", "issue", "r1", "--host", "127.0.0.11"]) == 0
    assert "r1.pem exists" in one_line_error(capsys, "certs", "issue", "r1", "--host", "127.0.0.11")
    assert main(["certs", "issue", "r1", "--host", "127.0.0.11", "--force"]) == 0


def test_cli_check_and_config(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fleet = str(_fleet(tmp_path))
    assert main(["certs", "init", "--fleet", "hall"]) == 0
    assert main(["certs", "issue", "r1", "--host", "127.0.0.11"]) == 0
    assert main(["certs", "issue", "ops", "--client"]) == 0
    capsys.readouterr()
    assert main(["certs", "check", "--config", fleet]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines == [f"tendernet: error: {tmp_path.resolve()}/certs/r2.pem: missing "
                     "(`tendernet certs issue r2 --host 127.0.0.12`)"]
    assert main(["certs", "check", "--config", fleet, "--only", "r1"]) == 0
    assert main(["certs", "config", "r1", "--config", fleet]) == 0
    text = capsys.readouterr().out
    assert '"cert_common_names": [\n' in text and '"tn/hall/from/r1/**"' in text and '"enable_mtls": true' in text
    assert "'mallory' is not a principal" in one_line_error(capsys, "certs", "config", "mallory", "--config", fleet)


def test_clients_join_a_secured_fleet_only_as_a_principal_with_a_certificate(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    fleet = str(_fleet(tmp_path))
    assert "'mallory' is not a principal of fleet 'hall'" in one_line_error(capsys, "status", "--config", fleet,
                                                                           "--as", "mallory")
    line = one_line_error(capsys, "status", "--config", fleet)  # as ops, the first client: no files yet
    assert "TLS CA certificate" in line and "ca.pem" in line and "tendernet certs check" in line
    line = one_line_error(capsys, "agent", "--robot", "r1", "--config", fleet, "--max-s", "0.1")
    assert "ca.pem" in line
    path = tmp_path / "fleet.toml"
    path.write_text(path.read_text().replace('clients = ["ops"]', ""))
    assert "lists no clients" in one_line_error(capsys, "order", "paper-fig10", "--config", fleet)
