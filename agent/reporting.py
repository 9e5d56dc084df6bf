"""What the experiments and benchmarks share: a progress bar, and the JSON of a run's numbers.

Used by the paper's figures (:mod:`tendernet.agent.experiments`, Figure 13 in
:mod:`tendernet.agent.warehouse.experiment`) and ``tendernet bench``; it imports nothing of
the project, so each of them can use it without importing another.
"""

from __future__ import annotations

import json
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

__all__ = ["progress_bar", "write_json"]


@contextmanager
def progress_bar(description: str, total: int, quiet: bool = False) -> Iterator[Callable[[], None]]:
    """A rich progress bar (on stderr); yields the function that advances it by one step."""
    if quiet:
        yield lambda: None
        return
    with Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                  TimeElapsedColumn(), transient=False) as prog:
        task = prog.add_task(description, total=total)
        yield lambda: prog.advance(task)


def write_json(out: Path, name: str, data: dict) -> Path:
    """``data`` as ``out/NAME.json`` (the folder made if need be); returns the path."""
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.json"
    path.write_text(json.dumps(data, indent=1))
    return path
