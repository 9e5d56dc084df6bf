"""The robot's accepted contracts on local disk: versioned, written atomically and durably.

A confirmed contract is a promise to the tenderer, so it must survive a crash or a
power loss: every change rewrites the whole (small) list to a temporary file, fsyncs
it, keeps the current journal as the previous generation (``<name>.prev``), renames the
new one over the journal and fsyncs the directory, so the file on disk is always either
the old list or the new one, never a torn mix, and one generation back is kept.

The orders the robot tenders go to a file of their own beside it (``<name>.orders``,
written the same way, with its own ``.prev``), only when that set changes: an order
carries all its jobs, and rewriting 200 of them with each of the tenderer's own awards
made its journal write ten times the size of anyone else's, on the path of every round
(issue 10).  A journal written before holds its orders inside; they are read from there.

A journal that cannot be read (cut short by a power loss on a file system that does not
order the writes, emptied, garbled, or from another format version) is set aside as
``<name>.corrupt`` and the previous generation is resumed instead (it misses at most the
last change, which the tenderers' states and audits put right).  With neither readable,
the robot must not start empty and bid as if it held nothing (the tenderers believe it
holds its contracts): :attr:`Journal.recovering` is set and the agent reconciles with
the fleet first (agent.py).  Either way :attr:`Journal.problem` says what happened, for
the log, ``up`` and ``status``.
"""

from __future__ import annotations

import contextlib
import logging
import os
from pathlib import Path
from typing import TypeVar

import msgspec

from tendernet.protocol.messages import HeldContract, Order

log = logging.getLogger("tendernet.journal")

JOURNAL_VERSION = 1


class JournalFile(msgspec.Struct, kw_only=True):
    version: int
    robot: str = ""
    contracts: list[HeldContract]
    orders: list[Order] = []  # a journal written before the orders got their own file (OrdersFile)


class OrdersFile(msgspec.Struct, kw_only=True):
    """The orders this robot tenders: after a restart of the whole fleet nobody else knows the
    jobs a robot lost with its list, so the tenderer submits its orders again (agent.py)."""

    version: int
    robot: str = ""
    orders: list[Order] = []


def check(doc: JournalFile | OrdersFile, robot: str = "") -> str | None:
    """Why this journal must not be resumed (another format version, another robot), or None."""
    if doc.version != JOURNAL_VERSION:
        return f"format version {doc.version}, this agent writes {JOURNAL_VERSION}"
    if robot and doc.robot and doc.robot != robot:
        return f"it belongs to robot {doc.robot!r}, not {robot!r}"
    return None


D = TypeVar("D", JournalFile, OrdersFile)


def _read_doc(path: Path, kind: type[D], robot: str, detail: bool = True) -> tuple[D | None, str]:
    """The file at ``path`` decoded as ``kind`` and fit to resume, or (None, why not)."""
    try:
        doc = msgspec.json.decode(path.read_bytes(), type=kind)
    except (OSError, msgspec.DecodeError, RecursionError) as exc:
        return None, f"unreadable ({' '.join(str(exc).split())[:200]})" if detail else "unreadable"
    problem = check(doc, robot)
    return (None, problem) if problem else (doc, "")


def peek(path: Path, robot: str = "") -> tuple[int | None, str]:
    """What an agent starting on ``path`` would resume, read-only: (contracts, note).

    ``(n, "")``: the journal, ``n`` contracts; ``(n, note)``: the journal is unusable and
    the previous generation's ``n`` contracts would be resumed; ``(None, note)``: neither
    is usable, the agent would reconcile with the fleet before taking work.
    """
    def read(p: Path) -> tuple[int | None, str]:
        doc, why = _read_doc(p, JournalFile, robot, detail=False)
        return (None, why) if doc is None else (len(doc.contracts), "")

    n, why = read(path) if path.exists() else (None, "missing")
    if n is not None:
        return n, ""
    prev = path.with_name(path.name + ".prev")
    older, older_why = read(prev) if prev.exists() else (None, "no previous generation")
    if older is not None:
        return older, f"journal {why}: its previous generation is resumed"
    return None, f"journal {why}, previous generation: {older_why}"


class Journal:
    """Load once at start, :meth:`save` on every change of the held list."""

    def __init__(self, path: Path | None, robot: str = "") -> None:
        self.path = path
        self.robot = robot
        self.problem: str | None = None  # what was wrong with the journal at the last load, if anything
        self.recovering = False  # neither generation was usable: reconcile with the fleet first
        self.orders: dict[str, Order] = {}  # the orders the robot tenders, journaled with its contracts
        self.write_problem: str | None = None  # why the last save failed (a full or read-only disk); None: it did not
        self._held: list[HeldContract] = []

    @property
    def previous(self) -> Path | None:
        return None if self.path is None else self.path.with_name(self.path.name + ".prev")

    @property
    def orders_path(self) -> Path | None:
        return None if self.path is None else self.path.with_name(self.path.name + ".orders")

    def _load_orders(self) -> None:
        """The tendered orders: their file, else its previous generation, else what an older
        journal held inside (already in :attr:`orders`).  An unreadable one is logged and
        skipped: the feeders submit their orders again; the contracts must not be lost."""
        path = self.orders_path
        assert path is not None
        why = []
        for p in (path, path.with_name(path.name + ".prev")):
            if not p.exists():
                continue
            doc, problem = _read_doc(p, OrdersFile, self.robot)
            if doc is not None:
                self.orders = {o.order_id: o for o in doc.orders}
                break
            why.append(f"{p.name}: {problem}")
        if why:
            log.error("journal of tendered orders: %s", "; ".join(why))

    def _read(self, path: Path) -> tuple[list[HeldContract] | None, str | None]:
        doc, problem = _read_doc(path, JournalFile, self.robot)
        if doc is None:
            return None, problem
        self.orders = {o.order_id: o for o in doc.orders}
        return doc.contracts, None

    def load(self) -> list[HeldContract]:
        held = self._load_contracts()
        if self.path is not None:
            self._load_orders()
        return held

    def _load_contracts(self) -> list[HeldContract]:
        self.problem, self.recovering, self.orders = None, False, {}
        if self.path is None:
            return []
        prev = self.previous
        assert prev is not None
        why: str | None  # what is wrong with the file (None: nothing)
        if not self.path.exists():
            if not prev.exists():
                return []  # a first start
            why = "missing (lost between two renames)"
        else:
            contracts, why = self._read(self.path)
            if contracts is not None:
                self._held = list(contracts)
                return contracts
            self._set_aside()
        older, older_why = self._read(prev) if prev.exists() else (None, "no previous generation")
        if older is not None:
            self.problem = f"{why}; resumed the previous generation ({len(older)} contracts)"
            log.error("journal %s %s", self.path, self.problem)
            self.save(older)  # the previous generation is the journal again
            return older
        self.problem = f"{why}; previous generation: {older_why}"
        self.recovering = True
        log.error("journal %s %s: not starting empty as if nothing were held; reconciling with the fleet "
                  "before taking new work", self.path, self.problem)
        return []

    def _set_aside(self) -> None:
        assert self.path is not None
        with contextlib.suppress(OSError):
            os.replace(self.path, self.path.with_name(self.path.name + ".corrupt"))

    def save_orders(self, orders: dict[str, Order]) -> None:
        """The orders this robot tenders changed: journal them (their own file, see the module)."""
        self.orders = dict(orders)
        if self.orders_path is not None:
            try:
                _write_atomically(self.orders_path, msgspec.json.encode(OrdersFile(
                    version=JOURNAL_VERSION, robot=self.robot, orders=list(self.orders.values()))))
            except OSError as exc:  # the tender goes on (the file only helps a restart re-submit them)
                if self.write_problem is None:
                    self.write_problem = f"cannot write the journal {self.orders_path.name}: {exc.strerror or exc}"
                    log.error("%s: the orders this robot tenders are not journaled", self.write_problem)

    def save(self, held: list[HeldContract]) -> bool:
        """Journal ``held``; False if it could not be written (the robot then declines new
        contracts: see roles/bidder.py ``on_change``).

        A failing disk is said once per condition, and once when it clears.  While it fails,
        the journal on disk no longer says what the robot holds, so it is removed (removing
        needs no space): a crash meanwhile resumes as a lost journal, reconciling with the
        fleet before taking work, never from a stale list as if it were the truth."""
        self._held = list(held)
        if self.path is None:
            return True
        try:
            _write_atomically(self.path, msgspec.json.encode(JournalFile(
                version=JOURNAL_VERSION, robot=self.robot, contracts=list(held))))
        except OSError as exc:
            if self.write_problem is None:
                self.write_problem = f"cannot write the journal {self.path.name}: {exc.strerror or exc}"
                log.error("%s: declining new contracts, keeping the %d held; the journal on disk is removed, so a "
                          "crash now resumes by reconciling with the fleet", self.write_problem, len(held))
                for stale in (self.path, self.previous):
                    with contextlib.suppress(OSError):
                        if stale is not None:
                            stale.unlink()
            return False
        if self.write_problem is not None:
            log.warning("the journal %s is written again (%d contracts)", self.path.name, len(held))
            self.write_problem = None
        return True


def _write_atomically(path: Path, data: bytes) -> None:
    """``data`` as ``path``, durably; the file it replaces kept as ``<path>.prev``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    if path.exists():
        # one generation back; a crash between the two renames leaves the file missing and
        # the previous generation in place, which the loader resumes
        os.replace(path, path.with_name(path.name + ".prev"))
    os.replace(tmp, path)
    _fsync_dir(path.parent)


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
