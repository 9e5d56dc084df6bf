"""Bus.reopen on real Zenoh sessions (127.0.0.1, multicast off): what a robot resumed after a
pause past its lease does (docs/failure-model.md)."""

from __future__ import annotations

import queue
import time

import pytest

from tendernet.agent.runtime.procs import free_ports
from tendernet.protocol.bus import Bus, BusEvent, peer_config

pytestmark = pytest.mark.timeout(60)
WAIT_S = 15.0  # a bound on each wait, never a figure checked


def _until(bus: Bus, want, what: str) -> BusEvent:
    """The first event of ``bus`` for which ``want(event)``; fails after WAIT_S."""
    deadline = time.monotonic() + WAIT_S
    while time.monotonic() < deadline:
        try:
            event = bus.events.get(timeout=0.1)
        except queue.Empty:
            continue
        if want(event):
            return event
    pytest.fail(f"never: {what}")


def test_a_reopened_bus_is_a_new_peer_with_every_declaration_and_only_new_membership_events():
    pa, pb = free_ports(2)
    ea, eb = f"tcp/127.0.0.1:{pa}", f"tcp/127.0.0.1:{pb}"
    with Bus(peer_config([ea], [eb])) as a, Bus(peer_config([eb], [ea])) as b:
        for bus, me in ((a, "a"), (b, "b")):
            bus.subscribe(f"t/to/{me}")
            bus.declare_token(f"t/alive/{me}")
            bus.watch_liveliness("t/alive/*")
        _until(a, lambda e: e == BusEvent("alive", "t/alive/b"), "a sees b")
        _until(b, lambda e: e == BusEvent("alive", "t/alive/a"), "b sees a")
        a.events.put_nowait(BusEvent("gone", "t/alive/b"))  # a stale event of the old session ...
        a.events.put_nowait(BusEvent("msg", "t/to/a", b"kept"))  # ... and a message, which stays
        a.reopen()
        assert a.reopened == 1
        assert a.events.get_nowait() == BusEvent("msg", "t/to/a", b"kept")
        # to b, the old a went and a new one came; a's new session has b's token again (history)
        _until(b, lambda e: e == BusEvent("gone", "t/alive/a"), "b sees the old a go")
        _until(b, lambda e: e == BusEvent("alive", "t/alive/a"), "b sees the new a")
        _until(a, lambda e: e == BusEvent("alive", "t/alive/b"), "the new a sees b")
        deadline = time.monotonic() + WAIT_S  # the subscriptions were made again, both ways
        got_a = got_b = False
        while not (got_a and got_b) and time.monotonic() < deadline:
            b.put("t/to/a", b"to a")
            a.put("t/to/b", b"to b")
            time.sleep(0.1)
            for bus, key in ((a, "t/to/a"), (b, "t/to/b")):
                while not bus.events.empty():
                    e = bus.events.get_nowait()
                    if e.kind == "msg" and e.key == key:
                        got_a, got_b = got_a or bus is a, got_b or bus is b
        assert got_a and got_b
