"""The contract journal: round trip, torn / foreign files set aside, atomic and durable writes."""

from __future__ import annotations

import os

import msgspec
import pytest

from tendernet.agent.runtime import journal as journal_mod
from tendernet.agent.runtime.journal import JOURNAL_VERSION, Journal
from tendernet.protocol.messages import HeldContract, JobSpec

OLD = [HeldContract(order_id="o", job=JobSpec(job_id="j1", at=(1.0, 2.0), kind="pick", pieces=3), tenderer="t")]
NEW = [*OLD, HeldContract(order_id="o", job=JobSpec(job_id="j2", at=(3.0, 4.0)), tenderer="t", done=True)]


def test_round_trip(tmp_path):
    path = tmp_path / "deep" / "r1.journal.json"
    Journal(path, "r1").save(NEW)  # the folder is made
    again = Journal(path, "r1")
    assert again.load() == NEW and again.problem is None
    assert Journal(tmp_path / "none.json", "r1").load() == []  # a first start
    assert Journal(None, "r1").load() == []


def test_a_file_cut_short_is_set_aside_and_the_robot_starts_empty(tmp_path):
    path = tmp_path / "r1.journal.json"
    Journal(path, "r1").save(NEW)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # power lost mid-write (without the atomic rename)
    j = Journal(path, "r1")
    assert j.load() == []
    assert not path.exists() and (tmp_path / "r1.journal.json.corrupt").read_bytes() == data[: len(data) // 2]
    assert "unreadable" in j.problem


def test_another_format_version_or_robot_is_set_aside(tmp_path):
    path = tmp_path / "r1.journal.json"
    doc = journal_mod.JournalFile(version=JOURNAL_VERSION + 1, robot="r1", contracts=OLD)
    path.write_bytes(msgspec.json.encode(doc))
    j = Journal(path, "r1")
    assert j.load() == [] and f"version {JOURNAL_VERSION + 1}" in j.problem
    assert (tmp_path / "r1.journal.json.corrupt").exists() and not path.exists()
    Journal(path, "r2").save(OLD)
    j = Journal(path, "r1")
    assert j.load() == [] and "'r2'" in j.problem


def test_a_crash_after_the_temporary_file_leaves_the_old_journal_intact(tmp_path, monkeypatch):
    path = tmp_path / "r1.journal.json"
    Journal(path, "r1").save(OLD)
    before = path.read_bytes()

    def crash(*_args):
        raise SystemExit("power lost before the rename")

    monkeypatch.setattr(journal_mod.os, "replace", crash)
    with pytest.raises(SystemExit):
        Journal(path, "r1").save(NEW)
    monkeypatch.undo()
    assert (tmp_path / "r1.journal.json.tmp").exists()  # the new list was written aside...
    assert path.read_bytes() == before  # ...never over the journal
    assert Journal(path, "r1").load() == OLD
    Journal(path, "r1").save(NEW)  # the next save replaces the stale temporary file
    assert Journal(path, "r1").load() == NEW and not (tmp_path / "r1.journal.json.tmp").exists()


def test_save_fsyncs_the_file_before_the_rename_and_the_folder_after(tmp_path, monkeypatch):
    path = tmp_path / "r1.journal.json"
    calls = []
    real_fsync, real_replace = os.fsync, os.replace

    def fsync(fd):
        calls.append(("fsync", os.path.isdir(f"/proc/self/fd/{fd}") if os.path.exists("/proc/self/fd") else None))
        real_fsync(fd)

    def replace(a, b):
        calls.append(("replace", None))
        real_replace(a, b)

    monkeypatch.setattr(journal_mod.os, "fsync", fsync)
    monkeypatch.setattr(journal_mod.os, "replace", replace)
    Journal(path, "r1").save(OLD)
    assert [c[0] for c in calls] == ["fsync", "replace", "fsync"]
    if calls[0][1] is not None:  # Linux: the first is the file, the last the folder
        assert calls[0][1] is False and calls[2][1] is True


def test_up_counts_only_what_the_agent_would_resume(tmp_path):
    """`up` says how many contracts each journal holds; one the agent would set aside counts as None."""
    from tendernet.agent.runtime.fleetctl import journaled

    Journal(tmp_path / "R1.journal.json", "R1").save([HeldContract(order_id="o", job=JobSpec(job_id="j", at=(0, 0)),
                                                                   tenderer="t")])
    Journal(tmp_path / "R2.journal.json", "R1").save([])  # R1's journal under R2's name
    (tmp_path / "R3.journal.json").write_bytes(msgspec.json.encode({"version": 99, "contracts": []}))
    (tmp_path / "R4.journal.json").write_bytes(b'{"version": 1, "contr')
    counts = {p.name: n for p, n in journaled(tmp_path)}
    assert counts == {"R1.journal.json": 1, "R2.journal.json": None, "R3.journal.json": None,
                      "R4.journal.json": None}
    assert (tmp_path / "R3.journal.json").exists()  # read-only: nothing set aside by looking
