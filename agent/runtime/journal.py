"""The robot's accepted contracts on local disk: versioned, written atomically and durably.

A confirmed contract is a promise to the tenderer, so it must survive a crash or a
power loss: every change rewrites the whole (small) list to a temporary file, fsyncs
it, renames it over the journal and fsyncs the directory, so the file on disk is
always either the old list or the new one, never a torn mix.  A journal that cannot be
read (cut short, garbled, or from another format version) is reported and set aside
as ``<name>.corrupt``, and the robot starts empty: the tenderers re-tender what it held.
"""

from __future__ import annotations

import logging
import os
from pathlib import Path

import msgspec

from tendernet.protocol.messages import HeldContract

log = logging.getLogger("tendernet.journal")

JOURNAL_VERSION = 1


class JournalFile(msgspec.Struct, kw_only=True):
    version: int
    robot: str = ""
    contracts: list[HeldContract]


def check(doc: JournalFile, robot: str = "") -> str | None:
    """Why this journal must not be resumed (another format version, another robot), or None."""
    if doc.version != JOURNAL_VERSION:
        return f"format version {doc.version}, this agent writes {JOURNAL_VERSION}"
    if robot and doc.robot and doc.robot != robot:
        return f"it belongs to robot {doc.robot!r}, not {robot!r}"
    return None


def peek(path: Path, robot: str = "") -> int | None:
    """How many contracts an agent would resume from ``path`` (None: it would set it aside). Read-only."""
    try:
        doc = msgspec.json.decode(path.read_bytes(), type=JournalFile)
    except (OSError, msgspec.DecodeError, RecursionError):
        return None
    return None if check(doc, robot) else len(doc.contracts)


class Journal:
    """Load once at start, :meth:`save` on every change of the held list."""

    def __init__(self, path: Path | None, robot: str = "") -> None:
        self.path = path
        self.robot = robot
        self.problem: str | None = None  # why the last load found nothing usable

    def load(self) -> list[HeldContract]:
        self.problem = None
        if self.path is None or not self.path.exists():
            return []
        try:
            data = self.path.read_bytes()
            doc = msgspec.json.decode(data, type=JournalFile)
        except (OSError, msgspec.DecodeError, RecursionError) as exc:
            return self._set_aside(f"unreadable ({' '.join(str(exc).split())[:200]})")
        problem = check(doc, self.robot)
        if problem is not None:
            return self._set_aside(problem)
        return doc.contracts

    def _set_aside(self, why: str) -> list[HeldContract]:
        assert self.path is not None
        self.problem = why
        aside = self.path.with_name(self.path.name + ".corrupt")
        try:
            os.replace(self.path, aside)
        except OSError:
            aside = self.path
        log.error("journal %s %s; set aside as %s, starting empty", self.path, why, aside.name)
        return []

    def save(self, held: list[HeldContract]) -> None:
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        data = msgspec.json.encode(JournalFile(version=JOURNAL_VERSION, robot=self.robot, contracts=list(held)))
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)
        _fsync_dir(self.path.parent)


def _fsync_dir(folder: Path) -> None:
    """Make the rename itself durable (POSIX; a no-op where directories cannot be opened)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
