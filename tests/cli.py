"""How a test runs the command line and checks the one-line-error promise."""

from __future__ import annotations

from tendernet.agent.cli import main


def one_line_error(capsys, *args: str) -> str:
    """Run ``tendernet ARGS`` in-process; it must exit 2 with one ``tendernet: error:`` line, no traceback."""
    code = main(list(args))
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("tendernet: error:"), err
    assert "Traceback" not in err and ".rs:" not in err  # no Rust source locations either
    return lines[0]
