"""A raw Zenoh peer of a secured fleet, as its own process: ``python -m tests.integration.tlspeer SPEC``.

SPEC is JSON: ``fleet`` (a fleet file with ``[tls]``), ``as`` (the principal whose Zenoh
config it builds, as every tendernet process does: protocol/security.py), optionally
``cert`` / ``key`` / ``ca`` (other files: an impostor's), ``no_cert`` (TLS with no
client certificate), ``no_acl`` (no access control of its own), ``dial_only`` (no
listen endpoint), ``subscribe`` / ``liveliness`` (key expressions), ``put`` (``[key,
text]``, or ``[key, hex, "hex"]`` for bytes), ``tokens`` (liveliness keys),
``wait_peers`` and ``listen_s``.

It prints ``{"ready": n}`` once it has ``wait_peers`` Zenoh peers (or after 10 s), then
waits for a line on stdin, then declares its tokens, puts, listens ``listen_s`` seconds
and prints ``{"got": [[kind, key, payload], ...], "tokens": [...], "peers": n}``.  It imports
tendernet's bus and security modules only, so it opens exactly the config an agent would.
"""

from __future__ import annotations

import json
import sys
import threading
import time

import zenoh

from tendernet.protocol import security
from tendernet.protocol.bus import peer_config
from tendernet.protocol.fleet import load_fleet


def main(spec: dict) -> None:
    cfg = load_fleet(spec["fleet"])
    secure = security.zenoh_security(cfg, spec["as"]) or {}
    tls = dict(secure["transport/link/tls"])  # type: ignore[arg-type]
    for field, keys in (("cert", ("listen_certificate", "connect_certificate")),
                        ("key", ("listen_private_key", "connect_private_key")), ("ca", ("root_ca_certificate",))):
        for k in keys if field in spec else ():
            tls[k] = spec[field]
    if spec.get("no_cert"):
        tls = {"root_ca_certificate": tls["root_ca_certificate"], "verify_name_on_connect": True}
        secure.pop("access_control", None)
    secure["transport/link/tls"] = tls
    if spec.get("no_acl"):  # an intruder runs whatever config it likes
        secure.pop("access_control", None)
    listen, connect = security.endpoints_of(cfg, spec["as"])  # an intruder poses as a client: it only dials
    if spec.get("dial_only"):  # a second process with a robot's certificate, beside its agent
        listen, connect = [], list(security.listen_endpoints(cfg).values())
    got: list[list[str]] = []
    lock = threading.Lock()

    def on(kind: str):
        def record(sample: zenoh.Sample) -> None:
            with lock:
                got.append([kind if kind != "live" else f"live-{sample.kind}", str(sample.key_expr),
                            sample.payload.to_bytes().decode(errors="replace")])
        return record

    with zenoh.open(peer_config(listen, connect, cfg.zenoh.lease_ms, "", secure)) as s:
        keep = [s.declare_subscriber(k, on("put")) for k in spec.get("subscribe", [])]
        keep += [s.liveliness().declare_subscriber(k, on("live"), history=True) for k in spec.get("liveliness", [])]
        deadline = time.monotonic() + 10.0
        while len(list(s.info.peers_zid())) < spec.get("wait_peers", 0) and time.monotonic() < deadline:
            time.sleep(0.05)
        print(json.dumps({"ready": len(list(s.info.peers_zid()))}), flush=True)
        sys.stdin.readline()
        keep += [s.liveliness().declare_token(k) for k in spec.get("tokens", [])]
        time.sleep(0.3)
        for key, payload, *how in spec.get("put", []):
            s.put(key, bytes.fromhex(payload) if how == ["hex"] else payload.encode())
        time.sleep(spec.get("listen_s", 1.5))
        tokens = [str(r.ok.key_expr) for r in s.liveliness().get(f"tn/{cfg.name}/**", timeout=1.0) if r.ok]
        with lock:
            print(json.dumps({"got": got, "tokens": sorted(tokens), "peers": len(list(s.info.peers_zid()))}),
                  flush=True)
        for k in keep:
            k.undeclare()


if __name__ == "__main__":
    main(json.loads(sys.argv[1]))
