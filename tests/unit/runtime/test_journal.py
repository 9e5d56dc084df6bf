"""The contract journal: round trip, torn / foreign files set aside, atomic and durable writes."""

from __future__ import annotations

import os

import msgspec
import pytest

from tendernet.agent.runtime import journal as journal_mod
from tendernet.agent.runtime.journal import JOURNAL_VERSION, Journal
from tendernet.protocol.messages import HeldContract, JobSpec, Order

OLD = [HeldContract(order_id="o", job=JobSpec(job_id="j1", at=(1.0, 2.0), kind="pick", pieces=3), tenderer="t")]
NEW = [*OLD, HeldContract(order_id="o", job=JobSpec(job_id="j2", at=(3.0, 4.0)), tenderer="t", done=True)]


def test_round_trip(tmp_path):
    path = tmp_path / "deep" / "r1.journal.json"
    Journal(path, "r1").save(NEW)  # the folder is made
    again = Journal(path, "r1")
    assert again.load() == NEW and again.problem is None
    assert Journal(tmp_path / "none.json", "r1").load() == []  # a first start
    assert Journal(None, "r1").load() == []


def test_a_file_cut_short_with_no_previous_generation_is_set_aside_and_the_robot_recovers(tmp_path):
    path = tmp_path / "r1.journal.json"
    Journal(path, "r1").save(NEW)  # a first save: no previous generation yet
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])  # power lost mid-write (without the atomic rename)
    j = Journal(path, "r1")
    assert j.load() == [] and j.recovering  # not "starting empty" as if nothing were held
    assert not path.exists() and (tmp_path / "r1.journal.json.corrupt").read_bytes() == data[: len(data) // 2]
    assert "unreadable" in j.problem and "no previous generation" in j.problem


@pytest.mark.parametrize("damage", ["truncated", "empty", "garbage", "another robot's"])
def test_a_damaged_journal_resumes_its_previous_generation(tmp_path, damage):
    """Issue 8: a journal cut by a power loss used to mean 'starting empty' and all its
    contracts held by nobody; one generation back is kept and resumed instead."""
    path = tmp_path / "r1.journal.json"
    Journal(path, "r1").save(OLD)
    Journal(path, "r1").save(NEW)  # OLD is now the previous generation
    data = path.read_bytes()
    path.write_bytes({"truncated": data[:-7], "empty": b"", "garbage": os.urandom(64),
                      "another robot's": msgspec.json.encode(journal_mod.JournalFile(
                          version=JOURNAL_VERSION, robot="r2", contracts=NEW))}[damage])
    j = Journal(path, "r1")
    assert j.load() == OLD and not j.recovering and "previous generation" in j.problem
    assert Journal(path, "r1").load() == OLD  # and it is the journal again
    assert (tmp_path / "r1.journal.json.corrupt").exists()


def test_both_generations_damaged_means_recovering(tmp_path):
    path = tmp_path / "r1.journal.json"
    Journal(path, "r1").save(OLD)
    Journal(path, "r1").save(NEW)
    path.write_bytes(b"{")
    (tmp_path / "r1.journal.json.prev").write_bytes(b"")
    j = Journal(path, "r1")
    assert j.load() == [] and j.recovering and "previous generation: unreadable" in j.problem


def test_a_crash_between_the_two_renames_resumes_the_previous_generation(tmp_path, monkeypatch):
    path = tmp_path / "r1.journal.json"
    Journal(path, "r1").save(OLD)
    Journal(path, "r1").save(NEW)
    real = os.replace
    calls = []

    def crash_second(a, b):
        calls.append(b)
        if len(calls) == 2:
            raise SystemExit("power lost between the renames")
        real(a, b)

    monkeypatch.setattr(journal_mod.os, "replace", crash_second)
    with pytest.raises(SystemExit):
        Journal(path, "r1").save([])
    monkeypatch.undo()
    assert not path.exists()
    j = Journal(path, "r1")
    assert j.load() == NEW and "missing" in j.problem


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
    assert [c[0] for c in calls] == ["fsync", "replace", "fsync"]  # a first save: nothing to keep
    if calls[0][1] is not None:  # Linux: the first is the file, the last the folder
        assert calls[0][1] is False and calls[2][1] is True
    calls.clear()
    Journal(path, "r1").save(NEW)  # the current one becomes the previous generation, then the new one
    assert [c[0] for c in calls] == ["fsync", "replace", "replace", "fsync"]


def test_up_counts_only_what_the_agent_would_resume(tmp_path):
    """`up` says how many contracts each journal holds; one the agent would set aside counts as None."""
    from tendernet.agent.runtime.fleetctl import journaled

    Journal(tmp_path / "R1.journal.json", "R1").save([HeldContract(order_id="o", job=JobSpec(job_id="j", at=(0, 0)),
                                                                   tenderer="t")])
    Journal(tmp_path / "R2.journal.json", "R1").save([])  # R1's journal under R2's name
    (tmp_path / "R3.journal.json").write_bytes(msgspec.json.encode({"version": 99, "contracts": []}))
    (tmp_path / "R4.journal.json").write_bytes(b'{"version": 1, "contr')
    counts = {p.name: n for p, n, _note in journaled(tmp_path)}
    assert counts == {"R1.journal.json": 1, "R2.journal.json": None, "R3.journal.json": None,
                      "R4.journal.json": None}
    Journal(tmp_path / "R5.journal.json", "R5").save(OLD)
    Journal(tmp_path / "R5.journal.json", "R5").save(NEW)
    (tmp_path / "R5.journal.json").write_bytes(b"")
    notes = {p.name: (n, note) for p, n, note in journaled(tmp_path)}
    assert notes["R5.journal.json"] == (1, "journal unreadable: its previous generation is resumed")
    assert "previous generation" in notes["R4.journal.json"][1]
    assert (tmp_path / "R3.journal.json").exists()  # read-only: nothing set aside by looking


def test_an_agent_whose_journal_is_lost_says_so_and_takes_no_new_work_while_it_recovers(tmp_path):
    from tendernet.agent.runtime.agent import RECOVER_S, Agent
    from tendernet.protocol import keys
    from tendernet.protocol.messages import Award, CallForBids, Decline, NoBid, decode, encode
    from tests.fakes import FakeClock, FakeNetwork
    from tests.unit.runtime.test_agent_loop import FLEET, drain, fleet_config

    path = tmp_path / "r1.journal.json"
    path.write_bytes(b"\x00garbage")
    clock = FakeClock(100.0)
    net = FakeNetwork()
    agent = Agent(fleet_config(), "r1", journal_path=path, clock=clock)
    agent.open(bus=net.bus("r1"))
    peer = net.bus("r2")
    peer.declare_token(keys.alive(FLEET, "r2"))
    peer.subscribe(keys.inbox_of(FLEET, "r2"))  # answers go to the tenderer's inbox
    agent.step(0)
    answer = decode(agent.answer.data)
    assert answer.recovering and "unreadable" in answer.journal
    order_id = next(o for o in (f"o{k}" for k in range(100)) if agent.authority.rightful(o) == "r2")
    job = JobSpec(job_id="j", at=(1.0, 1.0))
    h = {"sender": "r2", "msg_id": "m"}
    for msg in (CallForBids(**h, order_id=order_id, round=1, tenderer="r2", pool=[job]),
                Award(**h, order_id=order_id, round=1, robot="r1", job=job)):
        peer.put(keys.inbox(FLEET, "r2", "r1"), encode(msg))
    agent.step(0)
    replies = drain(peer)
    assert [type(m) for m in replies if m.sender == "r1"] == [NoBid, Decline] and not agent.bidder.held
    clock.advance(RECOVER_S + 0.1)
    agent.step(0)
    assert not agent.recovering and not decode(agent.answer.data).recovering
    peer.put(keys.inbox(FLEET, "r2", "r1"), encode(Award(**h, order_id=order_id, round=2, robot="r1", job=job)))
    agent.step(0)
    assert agent.bidder.holds(order_id, "j")


ORDER = Order(sender="f", msg_id="m", order_id="o", jobs=[JobSpec(job_id=f"j{k}", at=(float(k), 0.0))
                                                           for k in range(200)])


def test_the_tendered_orders_have_their_own_file_written_only_when_they_change(tmp_path):
    """Issue 10: the tenderer rewrote its 200-job order with each of its own awards (its
    journal write ten times anyone else's, on the path of every round).  The contracts file
    holds contracts only; the orders file is written when the tendered set changes."""
    path = tmp_path / "r1.journal.json"
    j = Journal(path, "r1")
    j.save_orders({"o": ORDER})
    orders_file = tmp_path / "r1.journal.json.orders"
    written = orders_file.stat().st_mtime_ns, orders_file.read_bytes()
    for k in range(1, 4):
        j.save(NEW[:k])
    assert (orders_file.stat().st_mtime_ns, orders_file.read_bytes()) == written
    assert len(path.read_bytes()) < len(written[1]) / 20  # the contracts alone
    again = Journal(path, "r1")
    assert again.load() == NEW[:3] and again.orders == {"o": ORDER} and again.problem is None
    j.save_orders({})  # the order is over: the next start submits nothing again
    assert Journal(path, "r1").load() == NEW[:3] and Journal(path, "r1").orders == {}


def test_a_damaged_orders_file_resumes_its_previous_generation_and_never_costs_the_contracts(tmp_path):
    path = tmp_path / "r1.journal.json"
    j = Journal(path, "r1")
    j.save(NEW)
    j.save_orders({"o": ORDER})
    j.save_orders({"o": ORDER, "o2": msgspec.structs.replace(ORDER, order_id="o2")})
    (tmp_path / "r1.journal.json.orders").write_bytes(b"{garbage")
    again = Journal(path, "r1")
    assert again.load() == NEW and set(again.orders) == {"o"} and not again.recovering
    (tmp_path / "r1.journal.json.orders.prev").write_bytes(b"")
    again = Journal(path, "r1")
    assert again.load() == NEW and again.orders == {} and not again.recovering


def test_a_journal_written_before_the_orders_file_still_gives_its_orders(tmp_path):
    path = tmp_path / "r1.journal.json"
    path.write_bytes(msgspec.json.encode(journal_mod.JournalFile(version=JOURNAL_VERSION, robot="r1",
                                                                 contracts=NEW, orders=[ORDER])))
    j = Journal(path, "r1")
    assert j.load() == NEW and j.orders == {"o": ORDER}
