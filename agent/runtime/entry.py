"""One robot's agent process, started without the command-line app (what ``up`` spawns).

The supervisor starts every agent as ``python -m tendernet.agent agent --robot ...``.
Going through the Typer app cost each process the app's imports and, when it parses
options, pydantic (typer builds a pydantic adapter per parameter): about 10 MiB of
resident memory and a second of start-up on a loaded machine, for nothing an agent uses.
:func:`fast_agent` parses the agent command's options with argparse and runs
:func:`run_agent`, which the Typer ``agent`` command also calls; anything it does not
understand (``--help``, a bad value, a fleet file that does not load) is left to the
Typer app, which reports it as every command does.
"""

from __future__ import annotations

import argparse
import logging
import os
import signal
import threading
from pathlib import Path


def run_agent(robot: str, fleet_config, journal: Path | None = None, drop: float = 0.0, seed: int = 0,
              max_s: float | None = None, faults: str = "") -> None:
    """Run one robot's agent until SIGTERM / SIGINT or ``max_s``; ``fleet_config`` is loaded."""
    from tendernet.agent.runtime.agent import Agent

    fleet_config.robot(robot)  # a clear error for an unknown robot
    logging.basicConfig(level=logging.INFO, format=f"%(asctime)s {robot} %(name)s %(levelname)s %(message)s")
    stop = threading.Event()
    for sig in (signal.SIGTERM, signal.SIGINT):
        signal.signal(sig, lambda *_: stop.set())
    path = journal if journal is not None else Path(f".tendernet/{fleet_config.name}/{robot}.journal.json")
    if faults:  # the agent's Bus reads it (protocol.faults.ENV)
        os.environ["TENDERNET_FAULTS"] = faults
    Agent(fleet_config, robot, journal_path=path, drop=drop, seed=seed).run(stop, max_s)


def _parse(argv: list[str]) -> argparse.Namespace | None:
    """The agent command's options, or None for anything the Typer app should handle."""
    if any(a in ("--help", "-h") for a in argv):
        return None
    p = argparse.ArgumentParser(add_help=False, allow_abbrev=False, exit_on_error=False)
    p.add_argument("--robot", required=True)
    p.add_argument("--fleet", default=os.environ.get("TENDERNET_FLEET"))
    p.add_argument("--config", type=Path, default=os.environ.get("TENDERNET_CONFIG"))
    p.add_argument("--journal", type=Path)
    p.add_argument("--drop", type=float, default=0.0)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--max-s", dest="max_s", type=float)
    p.add_argument("--faults", default=os.environ.get("TENDERNET_FAULTS", ""))
    try:
        ns, rest = p.parse_known_args(argv)
    except (argparse.ArgumentError, SystemExit):
        return None
    if rest or not 0.0 <= ns.drop < 1.0:
        return None
    return ns


def fast_agent(argv: list[str]) -> bool:
    """Run the agent for ``argv`` (after ``agent``); False: not understood here, nothing started."""
    ns = _parse(argv)
    if ns is None:
        return False
    import re

    from tendernet.agent.runtime.fleetctl import resolve_fleet
    from tendernet.protocol.faults import FaultSpecError, parse_faults
    from tendernet.protocol.types import ID_MAX, ID_PATTERN

    if ns.fleet is not None and not (len(ns.fleet) <= ID_MAX and re.match(ID_PATTERN, ns.fleet)
                                     and ns.fleet.strip(".")):
        return False
    try:
        parse_faults(ns.faults)
        fleet = ns.fleet
        if ns.config is not None and fleet is not None and fleet == os.environ.get("TENDERNET_FLEET"):
            fleet = None  # the name came from the environment: a --config flag beats it (as the app does)
        cfg = resolve_fleet(fleet, ns.config)
        cfg.robot(ns.robot)
    except (FaultSpecError, ValueError, OSError, KeyError):
        return False  # the app says what is wrong, in its words
    run_agent(ns.robot, cfg, ns.journal, ns.drop, ns.seed, ns.max_s, ns.faults)
    return True


def fast_agent_exit(argv: list[str]) -> int | None:
    """:func:`fast_agent` with the app's exit rules: its status, or None when the app should handle ``argv``.

    What the agent raises for a user's mistake (a robot id already live, an endpoint
    that cannot be opened: :class:`~tendernet.protocol.errors.TendernetError`) is one
    line on stderr and status 2, a failed run status 1, as every command reports them.
    """
    import sys

    from tendernet.protocol.errors import RunError, TendernetError

    try:
        return 0 if fast_agent(argv) else None
    except RunError as exc:
        sys.stderr.write(f"tendernet: failed: {' '.join(str(exc).split())}\n")
        return 1
    except TendernetError as exc:
        sys.stderr.write(f"tendernet: error: {' '.join(str(exc).split())}\n")
        return 2
    except KeyboardInterrupt:
        sys.stderr.write("tendernet: interrupted\n")
        return 130
    except OSError as exc:  # e.g. a journal folder that cannot be written
        where = f": {exc.filename}" if exc.filename else ""
        sys.stderr.write(f"tendernet: error: {exc.strerror or exc}{where}\n")
        return 2
