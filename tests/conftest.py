"""Shared fixtures: shipped instances and small seeded problems."""

from __future__ import annotations

import os

import numpy as np
import pytest
from hypothesis import settings

from tendernet.agent.catalog import load_instance
from tendernet.agent.planner import problem_from_instance

settings.register_profile("ci", deadline=None, max_examples=40, derandomize=True)
settings.register_profile("dev", deadline=None, max_examples=25)
settings.load_profile("ci" if os.environ.get("CI") else "dev")


@pytest.fixture(scope="session")
def fig10():
    return load_instance("paper-fig10")


@pytest.fixture(scope="session")
def fig10_problem(fig10):
    return problem_from_instance(fig10)


@pytest.fixture
def rng():
    return np.random.default_rng(12345)


# --- nothing swallowed -----------------------------------------------------------------
# The agent's loop guards every step: a failure is counted in Agent.faults and the robot
# goes on (runtime/agent.py).  So a test whose agent raised on every step would still pass,
# unless somebody looks: this fixture looks, for every Agent built during the test, and
# fails the test if one recorded a fault the test did not declare with
# ``@pytest.mark.faults("kind", ...)`` (a kind ending in "*" declares every kind it prefixes).

@pytest.fixture(autouse=True)
def _agents_record_no_undeclared_fault(request, monkeypatch):
    from tendernet.agent.runtime.agent import Agent

    made: list[Agent] = []
    built = Agent.__post_init__

    def track(self: Agent) -> None:
        built(self)
        made.append(self)

    monkeypatch.setattr(Agent, "__post_init__", track)
    yield made
    declared = [k for m in request.node.iter_markers("faults") for k in m.args]

    def allowed(kind: str) -> bool:
        return any(kind == d or (d.endswith("*") and kind.startswith(d[:-1])) for d in declared)

    undeclared = sorted(f"{a.me.id}: {kind} x{n}" for a in made for kind, n in a.faults.items()
                        if n and not allowed(kind))
    if undeclared:
        pytest.fail("an agent recorded faults the test did not declare (@pytest.mark.faults): "
                    + "; ".join(undeclared), pytrace=False)
