"""Checked by mypy (pyproject.toml [tool.mypy] files), imported by tests/unit/test_protocols.py:
the real classes and the tests' fakes satisfy the same seams (BusLike, Driver, Tender).

A fake that lacks a method the agent calls (the StubTender of old lacked five) fails here
statically, and the unit test fails at run time.
"""

from __future__ import annotations

from tendernet.agent.drivers.base import Driver
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.agent.runtime.orderbook import Tender
from tendernet.protocol.bus import Bus, BusLike
from tests.fakes import FakeBus, FakeDriver


def buses(real: Bus, fake: FakeBus) -> list[BusLike]:
    return [real, fake]


def drivers(fake: FakeDriver) -> list[Driver]:
    return [fake]


def tenders(real: OrderTender) -> list[Tender]:
    return [real]
