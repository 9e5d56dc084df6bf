"""``--objective`` on plan, negotiate, run and bench: a bad value is one line and status 2
(before any process starts); plan prints and writes what it minimised."""

from __future__ import annotations

import pytest

from tendernet.agent.cli import main
from tendernet.protocol.instance import decode_plan
from tests.cli import one_line_error

COMMANDS = [("plan", "paper-fig10"), ("negotiate", "paper-fig10"), ("run", "paper-fig10"),
            ("bench", "--no-ortools", "--sizes", "3x6")]


@pytest.mark.parametrize("command", COMMANDS, ids=lambda c: c[0])
@pytest.mark.parametrize("bad", ["fastest", "MAKESPAN", ""])
def test_a_bad_objective_is_one_line_and_status_2(capsys, command, bad):
    line = one_line_error(capsys, *command, "--objective", bad)
    assert "--objective" in line and "makespan" in line and "distance" in line, line


def test_plan_json_says_which_objective_and_reports_both_totals(capsys, fig10):
    for objective in ("distance", "makespan"):
        assert main(["plan", "paper-fig10", "--json", "--objective", objective]) == 0
        plan = decode_plan(capsys.readouterr().out.encode(), fig10)
        assert plan.objective == objective
        assert plan.total_distance == pytest.approx(46.197804, abs=1e-6)
        assert plan.makespan_s == pytest.approx(32.476215, abs=1e-5)
        assert plan.distance_variance == pytest.approx(0.653655, abs=1e-6)


def test_plan_text_shows_both_totals_the_variance_and_the_objective(capsys):
    assert main(["plan", "paper-fig10", "--objective", "distance"]) == 0
    out = capsys.readouterr().out
    for needle in ("total distance 46.198", "makespan 32.5 s", "longest route 16.238", "variance 0.654",
                   "objective distance"):
        assert needle in out, out


def test_the_default_objective_is_makespan(capsys):
    assert main(["plan", "paper-fig10", "--seed", "1"]) == 0
    assert "objective makespan" in capsys.readouterr().out
