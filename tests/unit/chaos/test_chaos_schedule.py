"""Process and network fault schedules, journal corruption, the named scenarios."""

from __future__ import annotations

import random

import pytest

from tendernet.agent.chaos.faults import FaultError, ProcessFault, corrupt_journal, parse_fault
from tendernet.agent.chaos.scenarios import SCENARIOS, by_name
from tendernet.agent.runtime.journal import Journal
from tendernet.protocol.messages import HeldContract, JobSpec


@pytest.mark.parametrize("text, fault", [
    ("kill:tenderer@allocating", ProcessFault("kill", "tenderer", "allocating")),
    ("stop:contractor@settled/6", ProcessFault("stop", "contractor", "settled", 6.0)),
    ("stop:contractor@settled", ProcessFault("stop", "contractor", "settled", 6.0)),  # the default duration
    ("restart:tenderer@allocating/2.5", ProcessFault("restart", "tenderer", "allocating", 2.5)),
    ("restart:contractor@settled/3:garbage", ProcessFault("restart", "contractor", "settled", 3.0, "garbage")),
    ("fleet-restart:contractor@settled/1:truncate",
     ProcessFault("fleet-restart", "contractor", "settled", 1.0, "truncate")),
    ("cut:tenderer@allocating/6", ProcessFault("cut", "tenderer", "allocating", 6.0)),
    ("split:half@allocating/6", ProcessFault("split", "half", "allocating", 6.0)),
    ("impostor:any@ready", ProcessFault("impostor", "any", "ready")),
    (" kill : bidder @ start ", ProcessFault("kill", "bidder", "start")),
])
def test_faults_parse_and_print_back(text, fault):
    assert parse_fault(text) == fault
    assert parse_fault(str(fault)) == fault


@pytest.mark.parametrize("text, words", [
    ("kill", "expected ACTION:TARGET@PHASE"),
    ("kill:tenderer", "expected ACTION:TARGET@PHASE"),
    ("nuke:tenderer@settled", "unknown action"),
    ("kill:boss@settled", "unknown target"),
    ("kill:tenderer@lunch", "unknown phase"),
    ("stop:contractor@settled/0", "needs a duration"),
    ("stop:contractor@settled/x", "not a number"),
    ("stop:contractor@settled/1000", "not in [0, 120]"),
    ("kill:contractor@settled:garbage", "only a restart reads a journal"),
    ("restart:contractor@settled/1:shredded", "unknown journal corruption"),
    ("split:tenderer@settled/3", "split takes target 'half'"),
    ("kill:half@settled", "split takes target 'half'"),
    ("impostor:any@settled", "phase 'ready'"),
])
def test_bad_faults_name_themselves(text, words):
    with pytest.raises(FaultError) as exc:
        parse_fault(text)
    assert words in str(exc.value) and text.split(":")[0] in str(exc.value)


def test_only_cuts_and_splits_need_namespaces():
    assert parse_fault("cut:tenderer@settled/2").needs_netns and parse_fault("split:half@settled/2").needs_netns
    assert not parse_fault("stop:tenderer@settled/2").needs_netns


def _journal(tmp_path):
    path = tmp_path / "r1.journal.json"
    held = [HeldContract(order_id="o1", job=JobSpec(job_id=f"j{k}", at=(k, 0)), tenderer="r2") for k in range(5)]
    Journal(path, "r1").save(held)
    return path, held


@pytest.mark.parametrize("how", ["truncate", "empty", "garbage"])
def test_a_corrupted_journal_is_what_the_agent_cannot_read(tmp_path, how):
    path, held = _journal(tmp_path)
    assert Journal(path, "r1").load() == held
    size = corrupt_journal(path, how, random.Random(1))
    assert path.stat().st_size == size
    assert (size == 0) == (how == "empty")
    journal = Journal(path, "r1")
    assert journal.load() == [] and journal.problem is not None  # set aside: today the robot starts empty


def test_corruption_is_seeded(tmp_path):
    path, _ = _journal(tmp_path)
    corrupt_journal(path, "garbage", random.Random(5))
    first = path.read_bytes()
    path, _ = _journal(tmp_path)
    corrupt_journal(path, "garbage", random.Random(5))
    assert path.read_bytes() == first


def test_the_named_scenarios():
    names = [s.name for s in SCENARIOS]
    assert len(names) == len(set(names))
    for s in SCENARIOS:
        assert by_name(s.name) is s and s.about and s.describe()
        assert s.netns == s.name.startswith("partition-")
    needed = {"drop-10", "drop-30", "delay", "duplicate", "reorder", "kill-bidder", "kill-contractor",
              "kill-tenderer", "restart-contractor", "restart-tenderer", "stop-contractor", "stop-tenderer",
              "partition-tenderer", "partition-half", "journal-truncate", "journal-empty", "journal-garbage",
              "duplicate-id"}
    assert needed <= set(names)
    with pytest.raises(KeyError, match="unknown scenario 'nope'"):
        by_name("nope")
