"""A secured fleet's Zenoh settings, from the fleet file's ``[tls]`` section alone.

Every process of a fleet with ``[tls]`` (agents, the twin, ``status``, ``order``, ``up``)
builds the same kind of Zenoh config at start, with its own certificate: TLS links only
(``protocols: ["tls"]``), the fleet CA as root, its ``<dir>/<name>.pem`` and ``.key`` as
listen and connect certificate, mutual TLS and ``verify_name_on_connect`` (the dialled
address must be a subjectAltName of the peer's certificate: ``tendernet certs issue
--host``), and one access-control section that binds each certificate's common name to
its own keys:

* for every principal P of the fleet (its robots, the ``clients`` listed in ``[tls]``
  and, with a ``[twin]``, the twin as ``twin``), what arrives from a peer whose
  certificate says CN = P may *speak* (``put``, ``delete``, ``reply``,
  ``liveliness_token``) only under ``tn/<fleet>/from/P/**``: the key scheme puts
  everything P publishes, declares as a token or answers from a queryable there
  (:func:`speaker_root`), so P can only speak as itself;
* declarations (subscribers, queryables, liveliness subscribers and queries) and
  queries are allowed both ways on ``tn/<fleet>/**``, and everything a process sends on
  ``tn/<fleet>/**`` may leave it (ZENOH.md, "ACL trap": one's own egress is filtered
  too, so a denied subscriber declaration would deliver nothing);
* everything else is denied, so a peer whose certificate names no principal (signed by
  the fleet CA, but not listed) gets nothing and changes nothing, and a peer without a
  certificate signed by the fleet CA does not get past the TLS handshake.

What zenoh 1.10 filters was verified with real processes (tests/integration/test_tls.py,
deploy/README.md "Secured fleet"): a rule allows a message only if one of its key
expressions *includes* the message's key, so a put on a wildcard key such as
``tn/<fleet>/from/**`` is denied too; token declarations are filtered per key on
ingress.  The binding holds in the full peer mesh tendernet uses, where every message
arrives straight from the peer that sent it (peers do not forward for other peers).

Pure: no zenoh import (``protocol/bus.py`` applies the settings, ``tendernet certs
config`` prints them).
"""

from __future__ import annotations

from pathlib import Path

from tendernet.protocol.fleet import TWIN_PRINCIPAL, FleetConfig, FleetError
from tendernet.protocol.keys import fleet_root, space_of

TWIN = TWIN_PRINCIPAL  # the twin's principal: its certificate is <dir>/twin.pem
CA_NAME = "ca"
CA_CERT = "ca.pem"
CA_KEY = "ca.key"  # stays on the machine that issues certificates; no process reads it

SPEAK = ["put", "delete", "reply", "liveliness_token"]
LISTEN = ["declare_subscriber", "declare_queryable", "declare_liveliness_subscriber", "liveliness_query", "query"]


def speaker_root(fleet: str, principal: str) -> str:
    """``tn/<fleet>/from/<principal>``: the key scheme's prefix of everything ``principal`` says."""
    return space_of(fleet, principal).removesuffix("/**")


def principals(cfg: FleetConfig) -> list[str]:
    """Everyone with a certificate in this fleet: robots, then clients, then the twin (if any)."""
    out = [r.id for r in cfg.robots] + (list(cfg.tls.clients) if cfg.tls else [])
    if cfg.twin.listen is not None:
        out.append(TWIN)
    return out


def listen_endpoints(cfg: FleetConfig) -> dict[str, str]:
    """principal -> the endpoint it listens on (robots and the twin; clients only dial)."""
    out = {r.id: r.listen for r in cfg.robots}
    if cfg.twin.listen is not None:
        out[TWIN] = cfg.twin.listen
    return out


def endpoints_of(cfg: FleetConfig, principal: str) -> tuple[list[str], list[str]]:
    """(listen, connect) of a principal's process, as the agent, the twin and the feeder open them."""
    listens = listen_endpoints(cfg)
    own = listens.get(principal)
    dial = [e for p, e in listens.items() if p != principal]
    return ([own] if own else []), dial + list(cfg.zenoh.connect)


def default_client(cfg: FleetConfig) -> str:
    """The identity a client command (``status``, ``order``, ``up``) uses when none is given."""
    if cfg.tls is None:
        return "feeder"
    if not cfg.tls.clients:
        raise FleetError(f"fleet {cfg.name!r} is secured ([tls]) but lists no clients: add e.g. "
                         "clients = [\"ops\"] to [tls] and `tendernet certs issue ops --client`")
    return cfg.tls.clients[0]


def check_principal(cfg: FleetConfig, principal: str) -> str:
    if cfg.tls is not None and principal not in principals(cfg):
        raise FleetError(f"{principal!r} is not a principal of fleet {cfg.name!r} "
                         f"(robots, [tls] clients, twin: {', '.join(principals(cfg))})")
    return principal


def access_control(cfg: FleetConfig) -> dict:
    """The ACL every process of the fleet runs (the same for all; see the module docstring)."""
    everything = f"{fleet_root(cfg.name)}/**"
    rules = [
        {"id": "listen", "messages": LISTEN, "flows": ["ingress", "egress"], "permission": "allow",
         "key_exprs": [everything]},
        {"id": "send", "messages": SPEAK, "flows": ["egress"], "permission": "allow", "key_exprs": [everything]},
    ]
    subjects, policies = [], []
    for p in principals(cfg):
        rules.append({"id": f"speak-{p}", "messages": SPEAK, "flows": ["ingress"], "permission": "allow",
                      "key_exprs": [space_of(cfg.name, p)]})
        subjects.append({"id": f"cn-{p}", "cert_common_names": [p]})
        policies.append({"id": f"as-{p}", "rules": ["listen", "send", f"speak-{p}"], "subjects": [f"cn-{p}"]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def tls_files(cfg: FleetConfig, principal: str) -> dict[str, str]:
    assert cfg.tls is not None
    d = Path(cfg.tls.dir)
    return {"root_ca_certificate": str(d / CA_CERT), "certificate": str(d / f"{principal}.pem"),
            "private_key": str(d / f"{principal}.key")}


def zenoh_security(cfg: FleetConfig, principal: str) -> dict[str, object] | None:
    """Zenoh config path -> value for ``principal`` in a secured fleet (None without ``[tls]``).

    ``protocol/bus.py`` writes these over the peer settings.
    """
    if cfg.tls is None:
        return None
    check_principal(cfg, principal)
    f = tls_files(cfg, principal)
    tls = {"root_ca_certificate": f["root_ca_certificate"],
           "listen_certificate": f["certificate"], "listen_private_key": f["private_key"],
           "connect_certificate": f["certificate"], "connect_private_key": f["private_key"],
           "enable_mtls": True, "verify_name_on_connect": True, "close_link_on_expiration": True}
    return {"transport/link/protocols": ["tls"], "transport/link/tls": tls, "access_control": access_control(cfg)}


def nested(settings: dict[str, object]) -> dict:
    """``{"a/b": 1}`` -> ``{"a": {"b": 1}}``: a path -> value map as the JSON5 document it describes."""
    out: dict = {}
    for path, value in settings.items():
        node = out
        *parents, leaf = path.split("/")
        for p in parents:
            node = node.setdefault(p, {})
        node[leaf] = value
    return out
