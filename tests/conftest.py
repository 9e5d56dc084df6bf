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
