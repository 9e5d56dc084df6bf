"""The seams hold at run time too: the real classes and the fakes satisfy BusLike, Driver and Tender."""

from __future__ import annotations

import inspect

import pytest

from tendernet.agent.drivers.base import Driver
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.agent.runtime.orderbook import Tender
from tendernet.protocol.bus import Bus, BusLike
from tendernet.protocol.messages import JobSpec, Order
from tests.fakes import FakeDriver, FakeNetwork
from tests.unit.runtime.test_agent_loop import StubTender


def _members(protocol: type) -> set[str]:
    return {n for n, _ in inspect.getmembers(protocol) if not n.startswith("_")} | set(
        getattr(protocol, "__annotations__", {}))


def test_the_fake_bus_is_a_bus():
    assert isinstance(FakeNetwork().bus("r1"), BusLike)
    missing = {m for m in _members(BusLike) if not hasattr(Bus, m) and m not in Bus.__init__.__code__.co_names}
    assert not missing, f"Bus lacks {missing}"


def test_the_fake_driver_is_a_driver():
    assert isinstance(FakeDriver(), Driver)


@pytest.mark.parametrize("make", [
    lambda: OrderTender(order=Order(sender="f", msg_id="m", order_id="o", jobs=[JobSpec(job_id="j", at=(0.0, 0.0))]),
                        me="r1", next_id=lambda: "x"),
    StubTender,
], ids=["OrderTender", "StubTender"])
def test_every_tender_has_all_the_agent_asks_of_one(make):
    tender = make()
    missing = sorted(m for m in _members(Tender) if not hasattr(tender, m))
    assert not missing, f"{type(tender).__name__} lacks {missing}"


def test_a_stub_missing_a_method_is_caught():
    class Partial(StubTender):
        @property
        def reconcile(self):  # the attribute lookup fails, as for a stub that never defined it
            raise AttributeError("reconcile")

    assert [m for m in _members(Tender) if not hasattr(Partial(), m)] == ["reconcile"]
