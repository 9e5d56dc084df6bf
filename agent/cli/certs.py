"""A secured fleet's certificates: ``certs init``, ``certs issue``, ``certs config``, ``certs check``."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from tendernet.agent.cli.app import FleetFile, FleetName, app, err, fail, fleet_config, out

certs_app = typer.Typer(help="A secured fleet's certificates: a fleet CA, one certificate per robot and client, "
                             "the Zenoh config they make, and a check of them all.", no_args_is_help=True,
                        rich_markup_mode=None)
app.add_typer(certs_app, name="certs")

Dir = Annotated[Path, typer.Option("--dir", help="Certificate directory (the fleet file's [tls] dir).")]
Force = Annotated[bool, typer.Option(help="Replace existing files.")]


@certs_app.command("init")
def init(
    fleet: Annotated[str, typer.Option("--fleet", help="The fleet's name (as in its fleet file).")],
    directory: Dir = Path("certs"),
    force: Force = False,
    days: Annotated[int, typer.Option(help="Validity in days.")] = 3650,
) -> None:
    """Make the fleet CA: DIR/ca.pem (copy to every host) and DIR/ca.key (keep it here, mode 0600)."""
    from tendernet.agent.certs import CertError, init_ca

    try:
        made = init_ca(directory, fleet, force=force, days=days)
    except CertError as exc:
        fail(str(exc), code=2)
    out.print(f"wrote {made.cert} (fleet {fleet} CA) and {made.key} (0600; never copy it to a robot)",
              highlight=False, markup=False, soft_wrap=True)


@certs_app.command("issue")
def issue(
    name: Annotated[str, typer.Argument(help="The principal: a robot id, a [tls] client, or 'twin'. Becomes the CN.")],
    host: Annotated[list[str] | None, typer.Option(
        "--host", help="An address others dial it on (its listen endpoint's host); an IP becomes an IP "
                       "subjectAltName, a name a DNS one. Repeat for several.")] = None,
    directory: Dir = Path("certs"),
    client: Annotated[bool, typer.Option("--client", help="Only dials (ops, status, order feeders): "
                                                          "client authentication, no --host needed.")] = False,
    force: Force = False,
    days: Annotated[int, typer.Option(help="Validity in days.")] = 825,
) -> None:
    """Issue DIR/NAME.pem and DIR/NAME.key (0600), signed by the fleet CA in DIR."""
    from tendernet.agent.certs import CertError, sans_of
    from tendernet.agent.certs import issue as issue_cert

    try:
        made = issue_cert(directory, name, host or [], client=client, force=force, days=days)
    except CertError as exc:
        fail(str(exc), code=2)
    from cryptography import x509

    sans = ", ".join(str(h) for h in sans_of(x509.load_pem_x509_certificate(made.cert.read_bytes()))) or "none"
    out.print(f"wrote {made.cert} (CN {name}, subjectAltNames: {sans}) and {made.key} (0600)",
              highlight=False, markup=False, soft_wrap=True)


@certs_app.command("config")
def config_cmd(
    name: Annotated[str, typer.Argument(help="The principal whose Zenoh config to print (robot id, client, twin).")],
    fleet: FleetName = None,
    config: FleetFile = None,
) -> None:
    """Print the Zenoh config NAME's process builds from the fleet file (JSON5: endpoints, TLS, the ACL)."""
    from tendernet.protocol import security
    from tendernet.protocol.bus import peer_settings

    cfg = fleet_config(fleet, config)
    if cfg.tls is None:
        fail("the fleet file has no [tls] section: its processes use plain links and no access control", code=2)
    try:
        secure = security.zenoh_security(cfg, name)
    except ValueError as exc:
        fail(str(exc), code=2)
    listen, connect = security.endpoints_of(cfg, name)
    settings = {**peer_settings(listen, connect, cfg.zenoh.lease_ms), **(secure or {})}
    if cfg.zenoh.config_file:
        out.print(f"// written over {cfg.zenoh.config_file}", highlight=False, markup=False, soft_wrap=True)
    out.print(json.dumps(security.nested(settings), indent=2), highlight=False, markup=False, soft_wrap=True)


@certs_app.command("check")
def check_cmd(
    fleet: FleetName = None,
    config: FleetFile = None,
    only: Annotated[list[str] | None, typer.Option(
        "--only", help="Check only these principals (on a robot's host, which holds its own key only).")] = None,
) -> None:
    """Check the fleet's certificates: signed by its CA, valid now, CN = name, SANs cover the listen host,
    key matches; one line per problem, exit status 2 on any."""
    from tendernet.agent.certs import check
    from tendernet.protocol import security

    cfg = fleet_config(fleet, config)
    if cfg.tls is None:
        fail("the fleet file has no [tls] section", code=2)
    names = security.principals(cfg)
    unknown = [n for n in only or [] if n not in names]
    if unknown:
        fail(f"{unknown[0]!r} is not a principal of fleet {cfg.name!r} ({', '.join(names)})", code=2)
    problems = check(cfg, only=only or None)
    for line in problems:
        err.print(f"tendernet: error: {line}", highlight=False, markup=False, soft_wrap=True)
    if problems:
        raise typer.Exit(2)
    checked = only or names
    out.print(f"{len(checked)} certificates of fleet {cfg.name} OK in {cfg.tls.dir} ({', '.join(checked)})",
              highlight=False, markup=False, soft_wrap=True)
