"""What the chaos code declares instead of keeping lists: which scenarios CI runs (and why not),
and the closed set of fault actions the campaign carries out (an unknown one fails loudly)."""

from __future__ import annotations

import random
import signal
from types import SimpleNamespace
from typing import get_args
from unittest import mock

import pytest

from tendernet.agent.chaos.campaign import _Run
from tendernet.agent.chaos.faults import Action, ProcessFault, parse_fault
from tendernet.agent.chaos.scenarios import SCENARIOS, Scenario


def test_every_scenario_ci_leaves_out_says_why():
    left_out = [s for s in SCENARIOS if not s.ci]
    assert left_out and all(s.why_not_ci.strip() for s in left_out)
    assert all(not s.why_not_ci for s in SCENARIOS if s.ci)
    assert any(s.ci for s in SCENARIOS)


@pytest.mark.parametrize("ci, why", [(False, ""), (False, "  "), (True, "too slow")])
def test_a_scenario_declares_ci_or_why_not_never_both_nor_neither(ci, why):
    with pytest.raises(ValueError, match="why_not_ci"):
        Scenario("s", "about", ci=ci, why_not_ci=why)


def _run_stub() -> mock.MagicMock:
    """A campaign run whose fleet, lab and clock are mocks: apply() only dispatches."""
    run = mock.MagicMock()
    run.config.robots = [SimpleNamespace(id=f"R{k}") for k in range(4)]
    run.rng = random.Random(0)
    run.aim.return_value = ("R1", "contractor R1 (3 jobs held)")
    run.index.return_value = 1
    return run


FAULTS = {"kill": "kill:contractor@settled", "stop": "stop:contractor@settled/6",
          "restart": "restart:tenderer@allocating/2", "fleet-restart": "fleet-restart:contractor@settled/1:empty",
          "cut": "cut:tenderer@allocating/6", "split": "split:half@allocating/6", "impostor": "impostor:any@ready"}


def test_every_action_has_an_example_here():
    assert set(FAULTS) == set(get_args(Action))


@pytest.mark.parametrize("action", sorted(FAULTS))
def test_every_action_is_carried_out(action):
    run = _run_stub()
    _Run.apply(run, parse_fault(FAULTS[action]))
    did = {
        "kill": run.fleet.kill.call_args_list == [mock.call("R1")],
        "stop": run.fleet.kill.call_args_list == [mock.call("R1", signal.SIGSTOP), mock.call("R1", signal.SIGCONT)],
        "restart": run.fleet.start_one.call_args_list == [mock.call("R1")],
        "fleet-restart": run.fleet.stop.called and run.fleet.start.called,
        "cut": run.lab.cut.call_args_list == [mock.call(1)] and run.lab.heal.call_args_list == [mock.call(1)],
        "split": run.lab.split.called and run.lab.join.called,
        "impostor": run.start_impostor.called,
    }
    assert did[action], run.mock_calls


def test_an_unknown_action_fails_loudly_before_doing_anything():
    fault = parse_fault("kill:contractor@settled")
    object.__setattr__(fault, "action", "explode")  # past the parser's check: a new action with no branch
    run = _run_stub()
    with pytest.raises(AssertionError, match="explode"):
        _Run.apply(run, fault)
    assert run.fleet.mock_calls == [] and run.lab.mock_calls == [] and run.aim.mock_calls == []


def test_the_parser_refuses_an_unknown_action_too():
    with pytest.raises(ValueError, match="unknown action"):
        ProcessFault("explode", "tenderer", "settled")  # type: ignore[arg-type]
