"""Fixtures shared by the agent-loop tests."""

from tests.unit.runtime.test_agent_loop import lone  # noqa: F401 - a fixture, found by name
