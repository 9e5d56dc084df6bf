"""The one Typer app every command module registers on, the consoles, and shared options.

Flags mean one thing everywhere: ``--fleet NAME`` is a fleet's name (environment
``TENDERNET_FLEET``), ``--config FILE`` a fleet file (``TENDERNET_CONFIG``); a value
given as a flag beats the environment, which beats the fleet file ``tendernet up``
left in ``.tendernet/<fleet>/``.
"""

from __future__ import annotations

import enum
import os
from pathlib import Path
from typing import Annotated, NoReturn

import typer
from rich.console import Console

app = typer.Typer(
    name="tendernet",
    help="Peer-to-peer task allocation for composite warehouse robots (Dong & Yang 2025).",
    add_completion=False,
    no_args_is_help=False,  # the root callback prints the help: see tendernet.agent.cli.main
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
)
out = Console()
err = Console(stderr=True)


@app.callback(invoke_without_command=True)
def _root(ctx: typer.Context) -> None:
    """Peer-to-peer task allocation for composite warehouse robots (Dong & Yang 2025)."""
    if ctx.invoked_subcommand is None:
        out.print(ctx.get_help(), highlight=False, markup=False)
        raise typer.Exit(0)


def fail(message: str, code: int = 1) -> NoReturn:
    """End a command with one line on stderr (``code`` 1: the run failed; 2: a user mistake)."""
    err.print(f"tendernet: {'error' if code == 2 else 'failed'}: {message}", highlight=False, markup=False,
              soft_wrap=True)
    raise typer.Exit(code)


def positive(value: int | None) -> int | None:
    if value is not None and value < 1:
        raise typer.BadParameter(f"must be >= 1, got {value}")
    return value


def probability(value: float) -> float:
    if not 0.0 <= value < 1.0:
        raise typer.BadParameter(f"must be in [0, 1), got {value}")
    return value


def fault_spec(value: str) -> str:
    """A message fault spec (``tendernet.protocol.faults``), checked before anything starts."""
    from tendernet.protocol.faults import FaultSpecError, parse_faults

    try:
        parse_faults(value or "")
    except FaultSpecError as exc:
        raise typer.BadParameter(str(exc)) from None
    return value or ""


def speedup_range(value: float | None) -> float | None:
    if value is not None and not 0 < value <= 10_000:
        raise typer.BadParameter(f"must be in (0, 10000], got {value:g}")
    return value


def fleet_name(value: str | None) -> str | None:
    """A fleet name becomes the folder ``.tendernet/<name>/``: only an id (no ``/``, no ``..``) may."""
    import re

    from tendernet.protocol.types import ID_MAX, ID_PATTERN

    if value is not None and not (len(value) <= ID_MAX and re.match(ID_PATTERN, value) and value.strip(".")):
        raise typer.BadParameter(f"not a fleet name (letters, digits, _ . -): {value!r}")
    return value


FleetName = Annotated[str | None, typer.Option(
    "--fleet", envvar="TENDERNET_FLEET", help="Fleet name (one started with `tendernet up` in this folder).",
    callback=fleet_name)]
FleetFile = Annotated[Path | None, typer.Option(
    "--config", envvar="TENDERNET_CONFIG", help="Fleet file (TOML or JSON).")]
As = Annotated[str | None, typer.Option(
    "--as", envvar="TENDERNET_AS", help="Who this client is in a secured fleet: one of the fleet file's [tls] "
                                        "clients, its certificate <dir>/<name>.pem (default: the first client).")]
Drop = Annotated[float, typer.Option(help="Fault injection: every agent drops each outgoing message with this "
                                          "probability.", callback=probability)]
Seed = Annotated[int, typer.Option(help="Seed of the GAs and fault injectors.")]


class ObjectiveName(enum.StrEnum):
    makespan = "makespan"
    distance = "distance"


Objective = Annotated[ObjectiveName | None, typer.Option(
    "--objective", help="What the plan minimises: the latest completion time (ties: total distance) or the "
                        "total distance alone (the paper's section 4.2). Default: the instance's, else makespan.")]


def fleet_config(fleet: str | None, config: Path | None):
    """The fleet file given, or the one ``tendernet up`` left for fleet ``fleet``."""
    from tendernet.agent.runtime.fleetctl import resolve_fleet
    from tendernet.protocol.fleet import FleetError

    if config is not None and fleet is not None and fleet == os.environ.get("TENDERNET_FLEET"):
        fleet = None  # the name came from the environment: a --config flag beats it
    try:
        return resolve_fleet(fleet, config)
    except FleetError:
        raise  # names the file and the path of the fault: printed as it is
    except ValueError as exc:
        raise typer.BadParameter(str(exc), param_hint="--fleet / --config") from None
