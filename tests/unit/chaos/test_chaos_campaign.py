"""The campaign's pure parts: the table's figures, replay commands, why namespaces are unavailable; the CLI's errors."""

from __future__ import annotations

import pytest

from tendernet.agent.chaos import netns
from tendernet.agent.chaos.campaign import RunResult, replay_command, summarize
from tendernet.agent.cli import main
from tests.cli import one_line_error


def test_the_summary_counts_violations_by_kind_and_recovery_percentiles():
    rs = [RunResult("kill-tenderer", 1, 5, 24, recovery_s=1.0, allocate_s=0.5),
          RunResult("kill-tenderer", 2, 5, 24, recovery_s=3.0, allocate_s=0.7),
          RunResult("kill-tenderer", 3, 5, 24, violations={"lost": 4, "duplicated": 1}),
          RunResult("kill-tenderer", 4, 5, 24, violations={"lost": 2}, recovery_s=2.0, first_recovery_s=1.5),
          RunResult("partition-half", 1, 5, 24, skipped="network namespaces need root")]
    tender, part = summarize(rs)
    assert (tender.runs, tender.failed, tender.skipped) == (4, 2, 0)
    assert tender.violations == {"lost": 2, "duplicated": 1} and tender.jobs == {"lost": 6, "duplicated": 1}
    assert tender.recovery_p50 == "2.00" and tender.never_recovered == 1
    assert tender.allocate_p50 == "0.60" and tender.first_p50 == "1.50"
    assert (part.runs, part.skipped, part.recovery_p50) == (0, 1, "-")
    assert part.skip_reason == "network namespaces need root"
    assert rs[0].ok and not rs[2].ok and not rs[4].ok


def test_the_replay_command_is_the_run_itself(tmp_path):
    assert replay_command("stop-contractor", 7, 5, 24, tmp_path) == \
        f"tendernet chaos stop-contractor --runs 1 --seed 7 --robots 5 --tasks 24 --keep {tmp_path}"


def test_namespaces_unavailable_without_root(monkeypatch):
    monkeypatch.setattr(netns, "_checked", None)
    monkeypatch.setattr(netns.os, "geteuid", lambda: 1000)
    assert "root" in netns.unavailable()
    monkeypatch.setattr(netns, "_checked", None)
    monkeypatch.setattr(netns.os, "geteuid", lambda: 0)
    monkeypatch.setattr(netns.shutil, "which", lambda name: None)
    assert "`ip`" in netns.unavailable()
    monkeypatch.setattr(netns, "_checked", None)


def test_a_lab_names_its_hosts_and_prefixes():
    lab = netns.NetLab(3, name="tnx")
    assert lab.hosts == ["tnx-h0", "tnx-h1", "tnx-h2"] and lab.bridge_ns == "tnx-br"
    assert lab.endpoint(2) == "tcp/10.77.0.3:7447"
    assert lab.prefix(0) == ["ip", "netns", "exec", "tnx-h0"]


@pytest.mark.parametrize("args, words", [
    (["chaos", "nope"], "unknown scenario 'nope'"),
    (["chaos", "drop-10,nope"], "unknown scenario 'nope'"),
    (["chaos", "all", "--runs", "0"], "--runs"),
    (["chaos", "all", "--robots", "2"], "--robots"),
    (["chaos", "all", "--tasks", "0"], "--tasks"),
    (["chaos", "all", "--seed", "x"], "--seed"),
])
def test_bad_arguments_are_one_line(capsys, args, words):
    assert words in one_line_error(capsys, *args)


def test_the_list(capsys):
    assert main(["chaos", "all", "--list"]) == 0
    text = capsys.readouterr().out
    assert "stop-contractor" in text and "kill-contractor" in text and len(text.splitlines()) == 24
    assert "expected to fail today" not in text  # every scenario the issue reported holds (issue 8)
