"""How far the executor got inside each job it started: a small durable file beside the journal.

A multi-stop job is many driver commands (``jobsteps.py``); a robot whose agent restarts
half-way must not pick again what is already in its tote.  So before each command is
sent the executor records (job, step, command id), and forgets the job once it has
reported its result.  A restarted executor resumes the job at the recorded step with
the **same command id**: a driver runs one id once (the Driver protocol), so a pick
that finished while the agent was down is reported done again and not repeated, and one
still running completes as usual.  At worst (a driver that forgot the id, e.g. a twin
restarted too) the one recorded step runs again; steps before it never do.

Written like the journal: a temporary file, fsynced, renamed over the old one, so the
file is always a whole record.  An unreadable file is ignored (the jobs start over from
their first step, as before this file existed) and said so in the log.
"""

from __future__ import annotations

import contextlib
import logging
import os
from pathlib import Path

import msgspec

log = logging.getLogger("tendernet.steplog")

MAX_ENTRIES = 64  # jobs started and not finished: at most a few; bounded all the same


class _Entry(msgspec.Struct, frozen=True):
    step: int
    cmd_id: str


class StepLog:
    """``key -> (step, cmd_id)`` of the jobs under way; ``path`` None keeps it in memory only."""

    def __init__(self, path: Path | None = None) -> None:
        self.path = path
        self._entries: dict[str, _Entry] = {}
        if path is not None and path.exists():
            try:
                self._entries = msgspec.json.decode(path.read_bytes(), type=dict[str, _Entry])
            except (OSError, msgspec.DecodeError, RecursionError) as exc:
                log.error("step log %s unreadable (%s): jobs under way start over from their first step",
                          path, " ".join(str(exc).split())[:200])

    @staticmethod
    def key(order_id: str, job_id: str) -> str:
        return f"{order_id}/{job_id}"

    def get(self, key: str) -> tuple[int, str] | None:
        e = self._entries.get(key)
        return None if e is None else (e.step, e.cmd_id)

    def record(self, key: str, step: int, cmd_id: str) -> None:
        self._entries.pop(key, None)
        self._entries[key] = _Entry(step, cmd_id)
        while len(self._entries) > MAX_ENTRIES:
            self._entries.pop(next(iter(self._entries)))
        self._save()

    def forget(self, key: str) -> None:
        if self._entries.pop(key, None) is not None:
            self._save()

    def keep_only(self, keys: set[str]) -> None:
        """Drop the records of jobs no longer held (withdrawn while the agent was down)."""
        stale = [k for k in self._entries if k not in keys]
        for k in stale:
            del self._entries[k]
        if stale:
            self._save()

    def _save(self) -> None:
        if self.path is None:
            return
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "wb") as fh:
            fh.write(msgspec.json.encode(self._entries))
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, self.path)
        with contextlib.suppress(OSError):
            fd = os.open(self.path.parent, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
