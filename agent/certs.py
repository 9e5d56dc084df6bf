"""A fleet's certificates: its CA, one certificate per principal, and a check of what is on disk.

``tendernet certs init`` makes the fleet CA (``ca.pem`` and ``ca.key``, an ECDSA P-256
key and a self-signed certificate that may only sign end-entity certificates);
``tendernet certs issue NAME --host ADDR ...`` a certificate ``NAME.pem`` with its key
``NAME.key``, signed by that CA: CN = NAME (what the Zenoh ACL binds to its keys) and a
subjectAltName per host (IP addresses as IP SANs, names as DNS SANs), because Zenoh's
``verify_name_on_connect`` checks the *dialled address* against the SANs, never the CN
(a CN-only certificate fails the TLS handshake, and the robots never connect: issue 9).
Robots and the twin listen and dial, so theirs are for both server and client
authentication and need a host; a client's (``--client``: ``ops``, a status or order
feeder) only dials, so it is for client authentication and needs none.  Private keys
are written with mode 0600, and never over an existing file unless ``force``.

:func:`check` reads a fleet's certificate directory against its fleet file and returns
one line per problem (what ``tendernet certs check`` prints).  Built on the
``cryptography`` library; no openssl is run.
"""

from __future__ import annotations

import datetime as dt
import ipaddress
import os
import re
import stat
from dataclasses import dataclass
from pathlib import Path

from cryptography import x509
from cryptography.exceptions import InvalidSignature
from cryptography.hazmat.primitives import hashes, serialization
from cryptography.hazmat.primitives.asymmetric import ec
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from tendernet.protocol import security
from tendernet.protocol.errors import TendernetError
from tendernet.protocol.fleet import FleetConfig
from tendernet.protocol.types import ID_MAX, ID_PATTERN

CA_DAYS = 3650  # the fleet CA: ten years
CERT_DAYS = 825  # a principal's certificate: the longest validity browsers accept, a sane default
BACKDATE = dt.timedelta(hours=1)  # "not before" an hour ago: clocks of a fleet are never exactly equal
MAX_HOSTS = 32

_DNS_LABEL = r"[A-Za-z0-9](?:[A-Za-z0-9\-]{0,61}[A-Za-z0-9])?"
_DNS = re.compile(rf"^{_DNS_LABEL}(?:\.{_DNS_LABEL})*$")


class CertError(TendernetError, ValueError):
    """A certificate that cannot be made: a bad name or host, no CA, a file in the way (one line)."""


Host = ipaddress.IPv4Address | ipaddress.IPv6Address | str


def parse_host(text: str) -> Host:
    """An IP address (IPv6 with or without brackets) or a DNS name; anything else is a :class:`CertError`."""
    raw = text[1:-1] if text.startswith("[") and text.endswith("]") else text
    try:
        return ipaddress.ip_address(raw)
    except ValueError:
        pass
    if len(text) <= 253 and _DNS.match(text) and not text.replace(".", "").isdigit():
        return text.lower()
    hint = " (give the address only, not an endpoint)" if "/" in text or ":" in text else ""
    raise CertError(f"not a host address or DNS name: {text!r}{hint}")


def check_name(name: str, what: str = "name") -> str:
    if not (len(name) <= ID_MAX and re.match(ID_PATTERN, name) and name.strip(".")):
        raise CertError(f"not a tendernet id (1-128 of letters, digits, '_', '.', '-'), so not a {what}: {name!r}")
    return name


@dataclass(frozen=True)
class Issued:
    cert: Path
    key: Path


def cert_path(directory: Path, name: str) -> Path:
    return Path(directory) / f"{name}.pem"


def key_path(directory: Path, name: str) -> Path:
    return Path(directory) / f"{name}.key"


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC)


def _in_the_way(paths: list[Path], force: bool) -> None:
    there = [p for p in paths if p.exists()]
    if there and not force:
        raise CertError(f"{there[0]} exists (--force replaces it)")


def _write(path: Path, data: bytes, mode: int) -> None:
    """Write a file created with ``mode`` (a key is never readable by others, not even for a moment)."""
    path.unlink(missing_ok=True)
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, mode)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
    os.chmod(path, mode)  # the umask may have cleared bits of a certificate's 0644


def _key_pem(key: ec.EllipticCurvePrivateKey) -> bytes:
    return key.private_bytes(serialization.Encoding.PEM, serialization.PrivateFormat.PKCS8,
                             serialization.NoEncryption())


def _cert_pem(cert: x509.Certificate) -> bytes:
    return cert.public_bytes(serialization.Encoding.PEM)


def init_ca(directory: Path, fleet: str, force: bool = False, days: int = CA_DAYS) -> Issued:
    """The fleet CA in ``directory``: ``ca.pem`` (copy it everywhere) and ``ca.key`` (keep it on one machine)."""
    check_name(fleet, "fleet name")
    directory = Path(directory)
    out = Issued(directory / security.CA_CERT, directory / security.CA_KEY)
    _in_the_way([out.cert, out.key], force)
    directory.mkdir(parents=True, exist_ok=True)
    key = ec.generate_private_key(ec.SECP256R1())
    name = x509.Name([x509.NameAttribute(NameOID.ORGANIZATION_NAME, "tendernet"),
                      x509.NameAttribute(NameOID.COMMON_NAME, f"tendernet fleet {fleet} CA")])
    now = _now()
    cert = (x509.CertificateBuilder().subject_name(name).issuer_name(name).public_key(key.public_key())
            .serial_number(x509.random_serial_number())
            .not_valid_before(now - BACKDATE).not_valid_after(now + dt.timedelta(days=days))
            .add_extension(x509.BasicConstraints(ca=True, path_length=0), critical=True)
            .add_extension(x509.KeyUsage(digital_signature=False, content_commitment=False, key_encipherment=False,
                                         data_encipherment=False, key_agreement=False, key_cert_sign=True,
                                         crl_sign=True, encipher_only=False, decipher_only=False), critical=True)
            .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
            .sign(key, hashes.SHA256()))
    _write(out.key, _key_pem(key), 0o600)
    _write(out.cert, _cert_pem(cert), 0o644)
    return out


def load_ca(directory: Path) -> tuple[x509.Certificate, ec.EllipticCurvePrivateKey]:
    directory = Path(directory)
    cert_file, key_file = directory / security.CA_CERT, directory / security.CA_KEY
    for f in (cert_file, key_file):
        if not f.exists():
            raise CertError(f"no fleet CA in {directory} ({f.name} missing; run `tendernet certs init` first)")
    try:
        cert = x509.load_pem_x509_certificate(cert_file.read_bytes())
        key = serialization.load_pem_private_key(key_file.read_bytes(), password=None)
    except (ValueError, TypeError) as exc:
        raise CertError(f"{directory}: the fleet CA cannot be read ({exc})") from None
    if not isinstance(key, ec.EllipticCurvePrivateKey) or key.public_key() != cert.public_key():
        raise CertError(f"{key_file} is not the key of {cert_file}")
    return cert, key


def issue(directory: Path, name: str, hosts: list[str], client: bool = False, force: bool = False,
          days: int = CERT_DAYS) -> Issued:
    """``NAME.pem`` and ``NAME.key`` in ``directory``, signed by its fleet CA (see the module docstring)."""
    check_name(name, "certificate name")
    if name in (security.CA_NAME,):
        raise CertError(f"{name!r} is the CA's file name; choose another name")
    parsed = [parse_host(h) for h in hosts]
    if len(parsed) > MAX_HOSTS:
        raise CertError(f"at most {MAX_HOSTS} --host values, got {len(parsed)}")
    if not parsed and not client:
        raise CertError(f"{name}: give --host ADDR (the address the others dial, as in its listen endpoint), "
                        "or --client for a principal that only dials (ops, status, order feeders)")
    if days < 1:
        raise CertError(f"--days must be >= 1, got {days}")
    directory = Path(directory)
    ca_cert, ca_key = load_ca(directory)
    out = Issued(cert_path(directory, name), key_path(directory, name))
    _in_the_way([out.cert, out.key], force)
    key = ec.generate_private_key(ec.SECP256R1())
    now = _now()
    usages = [ExtendedKeyUsageOID.CLIENT_AUTH] if client else [ExtendedKeyUsageOID.SERVER_AUTH,
                                                               ExtendedKeyUsageOID.CLIENT_AUTH]
    builder = (x509.CertificateBuilder()
               .subject_name(x509.Name([x509.NameAttribute(NameOID.COMMON_NAME, name)]))
               .issuer_name(ca_cert.subject).public_key(key.public_key())
               .serial_number(x509.random_serial_number())
               .not_valid_before(now - BACKDATE)
               .not_valid_after(min(now + dt.timedelta(days=days), ca_cert.not_valid_after_utc))
               .add_extension(x509.BasicConstraints(ca=False, path_length=None), critical=True)
               .add_extension(x509.KeyUsage(digital_signature=True, content_commitment=False, key_encipherment=False,
                                            data_encipherment=False, key_agreement=False, key_cert_sign=False,
                                            crl_sign=False, encipher_only=False, decipher_only=False), critical=True)
               .add_extension(x509.ExtendedKeyUsage(usages), critical=False)
               .add_extension(x509.SubjectKeyIdentifier.from_public_key(key.public_key()), critical=False)
               .add_extension(x509.AuthorityKeyIdentifier.from_issuer_public_key(ca_key.public_key()),
                              critical=False))
    if parsed:
        sans = [x509.IPAddress(h) if not isinstance(h, str) else x509.DNSName(h) for h in dict.fromkeys(parsed)]
        builder = builder.add_extension(x509.SubjectAlternativeName(sans), critical=False)
    cert = builder.sign(ca_key, hashes.SHA256())
    _write(out.key, _key_pem(key), 0o600)
    _write(out.cert, _cert_pem(cert), 0o644)
    return out


# --- reading back ---------------------------------------------------------------------------


def common_name(cert: x509.Certificate) -> str | None:
    names = cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)
    return str(names[0].value) if names else None


def sans_of(cert: x509.Certificate) -> list[Host]:
    try:
        ext = cert.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    except x509.ExtensionNotFound:
        return []
    # a certificate's IPAddress names are addresses (networks only appear in name constraints)
    ips: list[Host] = [a for a in ext.get_values_for_type(x509.IPAddress)
                       if isinstance(a, ipaddress.IPv4Address | ipaddress.IPv6Address)]
    return [*ips, *(n.lower() for n in ext.get_values_for_type(x509.DNSName))]


def _server_auth(cert: x509.Certificate) -> bool:
    try:
        usages = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
    except x509.ExtensionNotFound:
        return True
    return ExtendedKeyUsageOID.SERVER_AUTH in usages


def endpoint_host(endpoint: str) -> str:
    """``tls/10.0.0.1:7447`` -> ``10.0.0.1``; ``tls/[::1]:7447`` -> ``::1``."""
    host = endpoint.split("/", 1)[1].rsplit(":", 1)[0]
    return host[1:-1] if host.startswith("[") else host


def check(cfg: FleetConfig, only: list[str] | None = None, now: dt.datetime | None = None) -> list[str]:
    """Every problem of the fleet's certificate directory, one line each (empty: all good).

    ``only``: check these principals (and the CA) alone, as on a robot's host.
    """
    if cfg.tls is None:
        return ["the fleet file has no [tls] section"]
    directory = Path(cfg.tls.dir)
    problems: list[str] = []
    ca_file = directory / security.CA_CERT
    try:
        ca = x509.load_pem_x509_certificate(ca_file.read_bytes())
    except OSError as exc:
        return [f"{ca_file}: cannot read the fleet CA ({exc.strerror})"]
    except ValueError:
        return [f"{ca_file}: not a PEM certificate"]
    now = now or _now()
    if not ca.not_valid_before_utc <= now <= ca.not_valid_after_utc:
        problems.append(f"{ca_file}: the fleet CA is not valid now (valid {ca.not_valid_before_utc:%Y-%m-%d} to "
                        f"{ca.not_valid_after_utc:%Y-%m-%d})")
    listens = security.listen_endpoints(cfg)
    for name in security.principals(cfg):
        if only is not None and name not in only:
            continue
        problems += _check_one(directory, name, ca, listens.get(name), now)
    return problems


def _check_one(directory: Path, name: str, ca: x509.Certificate, listen: str | None, now: dt.datetime) -> list[str]:
    cert_file, key_file = cert_path(directory, name), key_path(directory, name)
    hint = f"tendernet certs issue {name} " + (f"--host {endpoint_host(listen)}" if listen else "--client")
    missing = [f for f in (cert_file, key_file) if not f.exists()]
    if missing:
        return [f"{missing[0]}: missing (`{hint}`)"]
    try:
        cert = x509.load_pem_x509_certificate(cert_file.read_bytes())
    except ValueError:
        return [f"{cert_file}: not a PEM certificate"]
    problems = []
    try:
        cert.verify_directly_issued_by(ca)
    except (ValueError, TypeError, InvalidSignature):
        problems.append(f"{cert_file}: not signed by this fleet's CA ({directory / security.CA_CERT})")
    if common_name(cert) != name:
        problems.append(f"{cert_file}: its common name is {common_name(cert)!r}, not {name!r} "
                        "(the ACL binds the CN to the keys it may speak on)")
    if not cert.not_valid_before_utc <= now <= cert.not_valid_after_utc:
        problems.append(f"{cert_file}: not valid now (valid {cert.not_valid_before_utc:%Y-%m-%d %H:%M} to "
                        f"{cert.not_valid_after_utc:%Y-%m-%d %H:%M} UTC)")
    if listen is not None:
        host = endpoint_host(listen)
        try:
            want = parse_host(host)
        except CertError:
            want = host.lower()
        if want not in sans_of(cert):
            have = ", ".join(str(h) for h in sans_of(cert)) or "none"
            problems.append(f"{cert_file}: no subjectAltName for {host}, the host of its listen endpoint {listen} "
                            f"(it has: {have}); the others' verify_name_on_connect fails (`{hint} --force`)")
        if not _server_auth(cert):
            problems.append(f"{cert_file}: issued with --client, but {name} listens (`{hint} --force`)")
    try:
        key = serialization.load_pem_private_key(key_file.read_bytes(), password=None)
    except (ValueError, TypeError):
        problems.append(f"{key_file}: not a PEM private key without a passphrase")
    else:
        if key.public_key() != cert.public_key():
            problems.append(f"{key_file}: does not match {cert_file}")
    if key_file.stat().st_mode & (stat.S_IRWXG | stat.S_IRWXO):
        problems.append(f"{key_file}: readable by others (chmod 600 {key_file})")
    return problems
