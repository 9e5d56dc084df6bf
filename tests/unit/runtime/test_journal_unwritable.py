"""A journal that cannot be written (a full or read-only disk; authority issue, item 7).

Found by the fault campaign: a 64 KiB tmpfs filling mid-order, contracts confirmed but not
journaled, one traceback per message kind and then silence, nothing in ``status``; after a
crash the stale list was resumed without a warning.  Now: the condition is said once (log,
and the contracts answer's ``journal`` that ``status`` shows) and once when it clears; a
contract the robot cannot journal is declined (the tenderer awards it elsewhere); what it
holds is kept; the journal on disk is removed, so a crash resumes as a lost journal
(reconciling with the fleet before taking work) rather than from a stale list."""

from __future__ import annotations

import errno
import logging

from tendernet.agent.runtime import journal as journal_mod
from tendernet.agent.runtime.agent import Agent
from tendernet.agent.runtime.journal import Journal
from tendernet.protocol import keys
from tendernet.protocol.messages import Award, Confirm, Decline, HeldContract, JobSpec, decode, encode
from tests.fakes import FakeClock, FakeNetwork
from tests.unit.runtime.test_agent_loop import FLEET, drain, fleet_config

HELD = [HeldContract(order_id="o", job=JobSpec(job_id="j1", at=(1.0, 2.0)), tenderer="t")]


class Disk:
    """The journal's writes, failing while ``full``."""

    def __init__(self, monkeypatch) -> None:
        self.full = False
        real = journal_mod._write_atomically

        def write(path, data):
            if self.full:
                raise OSError(errno.ENOSPC, "No space left on device", str(path))
            real(path, data)

        monkeypatch.setattr(journal_mod, "_write_atomically", write)


def test_a_journal_that_cannot_be_written_says_so_once_and_again_when_it_can(tmp_path, monkeypatch, caplog):
    disk = Disk(monkeypatch)
    path = tmp_path / "r1.journal.json"
    j = Journal(path, "r1")
    assert j.save(HELD)
    disk.full = True
    with caplog.at_level(logging.WARNING, logger="tendernet.journal"):
        assert not j.save(HELD) and not j.save([])
    assert j.write_problem is not None and "No space left" in j.write_problem
    assert sum("cannot write" in r.message for r in caplog.records) == 1  # once per condition
    assert not path.exists()  # a crash now resumes as a lost journal, not from a stale list
    assert Journal(path, "r1").load() == [] or Journal(path, "r1").recovering
    disk.full = False
    assert j.save(HELD) and j.write_problem is None
    assert Journal(path, "r1").load() == HELD


def test_an_agent_that_cannot_journal_a_contract_declines_it_and_status_shows_why(tmp_path, monkeypatch):
    disk = Disk(monkeypatch)
    net = FakeNetwork()
    agent = Agent(fleet_config(), "r1", journal_path=tmp_path / "r1.journal.json", clock=FakeClock(100.0))
    agent.open(bus=net.bus("r1"))
    peer = net.bus("r2")
    peer.declare_token(keys.alive(FLEET, "r2"))
    peer.subscribe(keys.inbox_of(FLEET, "r2"))
    agent.step(0)
    order_id = next(o for o in (f"o{k}" for k in range(100)) if agent.authority.rightful(o) == "r2")
    h = {"sender": "r2", "msg_id": "m"}
    first, second = JobSpec(job_id="j1", at=(1.0, 1.0)), JobSpec(job_id="j2", at=(2.0, 1.0))
    peer.put(keys.inbox(FLEET, "r2", "r1"), encode(Award(**h, order_id=order_id, round=1, robot="r1", job=first)))
    agent.step(0)
    assert [type(m) for m in drain(peer) if m.sender == "r1"] == [Confirm]
    disk.full = True
    peer.put(keys.inbox(FLEET, "r2", "r1"), encode(Award(**h, order_id=order_id, round=2, robot="r1", job=second)))
    agent.step(0)
    replies = [m for m in drain(peer) if m.sender == "r1"]
    assert [type(m) for m in replies] == [Decline] and "journal" in replies[0].reason
    assert [c.job.job_id for c in agent.bidder.held] == ["j1"]  # what it holds is kept
    assert "No space left" in decode(agent.answer.data).journal  # status shows it
    disk.full = False
    peer.put(keys.inbox(FLEET, "r2", "r1"), encode(Award(**h, order_id=order_id, round=3, robot="r1", job=second)))
    agent.step(0)
    assert agent.bidder.holds(order_id, "j2") and decode(agent.answer.data).journal == ""


def test_the_orders_file_failing_does_not_stop_a_tender(tmp_path, monkeypatch):
    from tendernet.protocol.messages import Order

    disk = Disk(monkeypatch)
    j = Journal(tmp_path / "r1.journal.json", "r1")
    disk.full = True
    j.save_orders({"o": Order(sender="f", msg_id="m", order_id="o", jobs=[JobSpec(job_id="j", at=(0.0, 0.0))])})
    assert j.write_problem is not None and set(j.orders) == {"o"}
