"""The ``tendernet`` command line: thin commands over the planner, the runtime and the twin.

Commands are grouped by area, each module registering on the one app
(:mod:`~tendernet.agent.cli.app`): offline planning (:mod:`.planning`), fleets
(:mod:`.fleet`), the digital twin (:mod:`.twin`), a secured fleet's certificates
(:mod:`.certs`).  Every user mistake (a bad argument, a malformed instance or fleet
file, a Zenoh endpoint that cannot be opened) ends in one line on stderr,
``tendernet: error: ...``, and exit status 2; a run that fails ends in
``tendernet: failed: ...`` and status 1; never a traceback.
"""

from __future__ import annotations

import sys

import typer
from typer.exceptions import TyperException

from tendernet.agent.cli import certs, chaos, fleet, orders, planning, top, twin  # noqa: F401 - they register their commands
from tendernet.agent.cli.app import app, err
from tendernet.protocol.errors import RunError, TendernetError

__all__ = ["app", "main"]


def _one_line(message: str) -> str:
    return " ".join(message.split())


def main(argv: list[str] | None = None) -> int:
    """Console entry point: runs the app and turns user mistakes into one-line errors."""
    command = typer.main.get_command(app)
    try:
        result = command.main(args=argv, prog_name="tendernet", standalone_mode=False)
    except TyperException as exc:  # usage errors: bad option, missing argument, bad value
        message = exc.format_message().replace("Value error, ", "")
        err.print(f"tendernet: error: {_one_line(message)}", highlight=False, markup=False, soft_wrap=True)
        return 2
    except RunError as exc:  # the fleet did not make it: not the user's mistake
        err.print(f"tendernet: failed: {_one_line(str(exc))}", highlight=False, markup=False, soft_wrap=True)
        return 1
    except TendernetError as exc:  # a malformed file, an id the wire cannot carry, Zenoh refusing
        err.print(f"tendernet: error: {_one_line(str(exc))}", highlight=False, markup=False, soft_wrap=True)
        return 2
    except (typer.Abort, KeyboardInterrupt):
        err.print("tendernet: interrupted", highlight=False, markup=False)
        return 130
    except OSError as exc:  # e.g. an unwritable --out or --plot path
        where = f": {exc.filename}" if exc.filename else ""
        err.print(f"tendernet: error: {exc.strerror or exc}{where}", highlight=False, markup=False, soft_wrap=True)
        return 2
    return result if isinstance(result, int) else 0


def _entry() -> None:
    sys.exit(main())


if __name__ == "__main__":
    _entry()
