"""How a test runs the command line and checks the one-line-error promise."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tendernet.agent.cli import main


def run_cli(*args: str, cwd: Path, timeout: float = 120, wide: bool = False) -> subprocess.CompletedProcess:
    """Run ``tendernet ARGS`` as a user does, in its own process (``wide``: no line wrapping)."""
    env = {**os.environ, "COLUMNS": "500"} if wide else None
    return subprocess.run([sys.executable, "-m", "tendernet.agent", *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd, env=env)


def one_line_error(capsys, *args: str) -> str:
    """Run ``tendernet ARGS`` in-process; it must exit 2 with one ``tendernet: error:`` line, no traceback."""
    code = main(list(args))
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("tendernet: error:"), err
    assert "Traceback" not in err and ".rs:" not in err  # no Rust source locations either
    return lines[0]
