"""The fakes the unit tests stand on (tests/fakes.py) behave like the things they replace."""

from __future__ import annotations

import pytest
import zenoh

from tendernet.agent.drivers.base import Driver
from tendernet.protocol import keys
from tendernet.protocol.errors import BusError
from tests.fakes import FakeClock, FakeDriver, FakeNetwork, intersects

PAIRS = [
    ("tn/f/robot/*/alive", "tn/f/robot/r1/alive"),
    ("tn/f/robot/*/alive", "tn/f/robot/r1/caps"),
    ("tn/f/robot/*/alive", "tn/g/robot/r1/alive"),
    ("tn/f/**", "tn/f/robot/r1/alive"),
    ("tn/f/**", "tn/f"),
    ("tn/**/alive", "tn/f/twin/alive"),
    ("tn/*/robot/*/contracts", "tn/f/robot/*/contracts"),
    ("tn/f/tender/*/reply", "tn/f/tender/o1/news"),
    ("tn/f/order/*", "tn/f/order/o1/x"),
    ("**", "tn/f/order/o1"),
    ("tn/*/*", "tn/f"),
]


@pytest.mark.parametrize(("a", "b"), PAIRS)
def test_key_matching_agrees_with_zenoh(a, b):
    assert intersects(a, b) == zenoh.KeyExpr(a).intersects(zenoh.KeyExpr(b))
    assert intersects(b, a) == intersects(a, b)


def test_the_clock_only_goes_forward():
    c = FakeClock(1.0)
    assert c() == 1.0 and c.advance(0.5) == 1.5
    c.set(2.0)
    assert c() == 2.0
    with pytest.raises(ValueError):
        c.set(1.0)
    with pytest.raises(ValueError):
        c.advance(-1)


def test_the_driver_records_and_completes_only_when_told():
    d = FakeDriver()
    assert isinstance(d, Driver)
    got = []
    d.on_complete(got.append)
    d.goto(1.0, 2.0, "c1", job_id="j")
    d.pick(3, "c2", job_id="j")
    assert [c.action for c in d.commands] == ["goto", "pick"] and got == []
    d.complete("c1")
    d.reject()
    assert [(c.cmd_id, c.kind) for c in got] == [("c1", "arrived"), ("c2", "rejected")]
    with pytest.raises(AssertionError):
        d.complete("never-sent")


def test_the_network_delivers_by_key_expression_to_the_sender_too():
    net = FakeNetwork()
    a, b = net.bus("a"), net.bus("b")
    a.subscribe("tn/f/order/*")
    seen = []
    b.subscribe("tn/f/**", callback=lambda k, p: seen.append((k, p)))
    assert b.put("tn/f/order/o1", b"x")
    assert a.events.get_nowait().payload == b"x"  # the subscriber's queue
    assert seen == [("tn/f/order/o1", b"x")]  # the callback, on the sender's own bus
    b.put("tn/f/robot/r/caps", b"y")
    assert a.events.empty() and len(seen) == 2
    a.serve(keys.contracts("f", "a"), lambda: b"A")
    b.serve(keys.contracts("f", "b"), lambda: b"B")
    assert sorted(p for _k, p in a.query(keys.contracts_all("f"))) == [b"A", b"B"]
    b.query_async(keys.contracts_all("f"), tag="t")
    kinds = [b.events.get_nowait() for _ in range(3)]
    assert [e.kind for e in kinds] == ["reply", "reply", "reply_done"] and {e.tag for e in kinds} == {"t"}


def test_liveliness_alive_then_gone_on_close_or_kill():
    net = FakeNetwork()
    a, b, c = net.bus("a"), net.bus("b"), net.bus("c")
    a.declare_token(keys.alive("f", "a"))
    b.watch_liveliness(keys.alive_all("f"))  # history: the present token first
    c.watch_liveliness(keys.alive_all("f"))
    c.declare_token(keys.alive("f", "c"))
    assert [(e.kind, e.key) for e in drain(b)] == [("alive", keys.alive("f", "a")), ("alive", keys.alive("f", "c"))]
    assert [e.key for e in drain(c)] == [keys.alive("f", "a"), keys.alive("f", "c")]  # its own too, as in Zenoh
    assert sorted(b.live_tokens(keys.alive_all("f"))) == [keys.alive("f", "a"), keys.alive("f", "c")]
    a.kill()
    c.close()
    assert [(e.kind, e.key) for e in drain(b)] == [("gone", keys.alive("f", "a")), ("gone", keys.alive("f", "c"))]
    assert b.live_tokens(keys.alive_all("f")) == []
    with pytest.raises(BusError):
        a.put("tn/f/order/o", b"")


def test_seeded_drops_repeat():
    def run(seed):
        net = FakeNetwork(drop=0.3, seed=seed)
        a, b = net.bus("a"), net.bus("b", drop=0.2, seed=seed)
        a.subscribe("tn/**")
        for k in range(200):
            b.put(f"tn/x/{k}", b"")
        return [e.key for e in drain(a)], b.dropped, net.lost

    first = run(1)
    assert first == run(1) and first != run(2)
    got, dropped, lost = first
    assert len(got) + dropped + lost == 200 and 20 < dropped < 70 and 20 < lost < 80


def drain(bus):
    out = []
    while not bus.events.empty():
        out.append(bus.events.get_nowait())
    return out
