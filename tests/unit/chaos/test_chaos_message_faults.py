"""Message faults: the spec, the per-kind decisions (seeded), the delay line on a fake clock, the bus's use."""

from __future__ import annotations

import random
import threading

import pytest

from tendernet.agent.runtime.procs import wait_until
from tendernet.protocol import bus as bus_module
from tendernet.protocol.bus import Bus, BusError, peer_config
from tendernet.protocol.faults import ENV, DelayLine, FaultSpecError, MessageFaults, Rule, parse_faults
from tendernet.protocol.messages import Award, JobSpec, NoBid, encode
from tests.fakes import FakeClock


def test_a_spec_parses_into_rules_per_kind():
    f = parse_faults("delay=50ms~20ms@award,confirm; dup=0.2; reorder=0.3/0.1@bid; drop=0.1@cfp")
    assert f.rules == (Rule("delay", seconds=0.05, jitter=0.02, kinds=frozenset({"award", "confirm"})),
                       Rule("dup", p=0.2, seconds=0.02),
                       Rule("reorder", p=0.3, seconds=0.1, kinds=frozenset({"bid"})),
                       Rule("drop", p=0.1, kinds=frozenset({"cfp"})))
    assert set(f.effective("award")) == {"delay", "dup"}
    assert set(f.effective("bid")) == {"dup", "reorder"}
    assert set(f.effective("state")) == {"dup"}
    assert not parse_faults("") and not parse_faults(" ; ")
    assert parse_faults("delay=1s@*").rules[0].kinds is None


def test_a_later_item_overrides_an_earlier_one_for_its_kinds():
    f = parse_faults("drop=0.5; drop=0@state")
    assert f.effective("state")["drop"].p == 0.0
    assert f.effective("bid")["drop"].p == 0.5


@pytest.mark.parametrize("spec, words", [
    ("jam=1", "unknown fault 'jam'"),
    ("drop", "expected NAME=VALUE"),
    ("drop=", "expected NAME=VALUE"),
    ("drop=1.5", "not in [0, 1]"),
    ("drop=x", "not a probability"),
    ("delay=11", "not in [0, 10]"),
    ("delay=-1", "not in [0, 10]"),
    ("delay=fast", "not a duration"),
    ("delay=0.1@bids", "unknown message kind bids"),
    ("dup=0.1@", "no message kind"),
])
def test_a_bad_spec_names_the_item(spec, words):
    with pytest.raises(FaultSpecError) as exc:
        parse_faults(spec)
    assert words in str(exc.value)


def test_decisions_drop_delay_duplicate_reorder():
    rng = random.Random(1)
    assert parse_faults("drop=1").decide("bid", rng) == []
    assert parse_faults("drop=0").decide("bid", rng) == [0.0]
    assert parse_faults("delay=0.2").decide("bid", rng) == [0.2]
    assert parse_faults("reorder=1/0.3").decide("bid", rng) == [0.3]
    copies = parse_faults("dup=1/0.05").decide("bid", rng)
    assert len(copies) == 2 and copies[0] == 0.0 and 0.0 <= copies[1] <= 0.05
    held = parse_faults("delay=0.1; reorder=1/0.3; dup=1/0.05").decide("bid", rng)
    assert held[0] == pytest.approx(0.4) and 0.1 <= held[1] <= 0.15  # the copy is not held back
    for _ in range(200):
        (d,) = parse_faults("delay=0.1~0.05").decide("x", rng)
        assert 0.1 <= d < 0.15
    assert parse_faults("drop=1@award").decide("bid", rng) == [0.0]  # other kinds untouched


def test_decisions_are_seeded_and_the_rates_are_what_the_spec_says():
    f = parse_faults("drop=0.3; dup=0.2")

    def series(seed):
        rng = random.Random(seed)
        return [tuple(f.decide("bid", rng)) for _ in range(2000)]

    a = series(7)
    assert a == series(7) and a != series(8)
    dropped = sum(1 for d in a if not d) / len(a)
    duplicated = sum(1 for d in a if len(d) == 2) / sum(1 for d in a if d)
    assert 0.26 < dropped < 0.34 and 0.16 < duplicated < 0.24


def test_the_kind_comes_from_the_payload_and_garbage_is_kind_unknown():
    f = parse_faults("drop=1@award")
    rng = random.Random(0)
    award = Award(sender="r1", msg_id="m1", order_id="o", round=1, robot="r2", job=JobSpec(job_id="j", at=(0, 0)))
    nobid = NoBid(sender="r1", msg_id="m2", order_id="o", round=1, robot="r1")
    assert f.decide_payload(encode(award), rng) == []
    assert f.decide_payload(encode(nobid), rng) == [0.0]
    assert f.decide_payload(b"\xff\x00garbage", rng) == [0.0]


# --- the delay line ------------------------------------------------------------------------


def test_the_delay_line_releases_in_due_order_on_a_fake_clock():
    clock = FakeClock()
    line = DelayLine(lambda k, p: None, clock=clock, thread=False)
    line.push(0.3, "k", b"late")
    line.push(0.1, "k", b"early")
    line.push(0.1, "k", b"early-too")  # the same due time: push order
    assert line.pop_due(clock()) == []
    clock.advance(0.1)
    assert line.pop_due(clock()) == [("k", b"early"), ("k", b"early-too")]
    assert line.next_due() == pytest.approx(0.3)
    clock.advance(0.25)
    assert line.pop_due(clock()) == [("k", b"late")]
    assert len(line) == 0 and line.next_due() is None


def test_the_delay_line_is_bounded_and_close_discards():
    clock = FakeClock()
    line = DelayLine(lambda k, p: None, clock=clock, max_pending=2, thread=False)
    assert line.push(1, "k", b"1") and line.push(1, "k", b"2")
    assert not line.push(1, "k", b"3")
    assert line.overflow == 1
    assert line.close() == 2
    assert not line.push(0, "k", b"4")  # closed


def test_reordering_lets_later_messages_overtake():
    """A held-back message leaves after the ones sent after it (fake clock, no thread)."""
    clock = FakeClock()
    line = DelayLine(lambda k, p: None, clock=clock, thread=False)
    f = parse_faults("reorder=1/0.1@bid")
    rng = random.Random(0)
    sent_now = []
    for k, kind in enumerate(["bid", "nobid", "nobid"]):
        (d,) = f.decide(kind, rng)
        if d > 0:
            line.push(d, "key", f"{k}".encode())
        else:
            sent_now.append(f"{k}".encode())
        clock.advance(0.01)
    clock.advance(0.1)
    assert sent_now + [p for _k, p in line.pop_due(clock())] == [b"1", b"2", b"0"]


def test_the_delay_line_thread_sends_when_due_and_never_blocks_the_caller():
    """The real thread on a fake clock: a copy leaves once the clock reaches its due time, never
    before; a push returns while the thread is busy sending (held inside ``send`` here)."""
    clock = FakeClock()
    sent: list[tuple[bytes, float]] = []  # (payload, the clock when it left)
    inside, release, left = threading.Event(), threading.Event(), threading.Event()

    def send(k, p):
        sent.append((p, clock()))
        if p == b"first":
            inside.set()
            release.wait(5.0)
            left.set()

    line = DelayLine(send, clock=clock)
    try:
        assert line.push(0.0, "k", b"first")  # due now
        assert inside.wait(5.0)  # the thread is sending it, and held there
        assert line.push(0.15, "k", b"b") and line.push(0.05, "k", b"a")
        assert not left.is_set()  # the pushes returned while the thread was still inside send
        release.set()
        assert len(line) == 2 and sent == [(b"first", 0.0)]  # the clock has not moved: nothing else is due
        clock.advance(0.05)
        wait_until(lambda: len(sent) == 2, 5.0, "the copy due at 0.05 sent")
        assert sent[1] == (b"a", pytest.approx(0.05)) and len(line) == 1  # b is not due yet
        clock.advance(0.1)
        wait_until(lambda: len(sent) == 3, 5.0, "the copy due at 0.15 sent")
        assert [p for p, _t in sent] == [b"first", b"a", b"b"] and sent[2][1] == pytest.approx(0.15)
        assert line.sent == 3
    finally:
        release.set()
        line.close()


# --- the bus applies it (no Zenoh session: a fake one takes the puts) ----------------------


class _Session:
    def __init__(self) -> None:
        self.puts: list[tuple[str, bytes]] = []
        self.lock = threading.Lock()

    def put(self, key, payload):
        with self.lock:
            self.puts.append((key, payload))

    def close(self):
        pass


def _bus(**kw) -> tuple[Bus, _Session]:
    bus = Bus(peer_config([], []), **kw)
    session = _Session()
    bus.session = session  # type: ignore[assignment]
    return bus, session


def test_the_bus_duplicates_and_delays_without_waiting(monkeypatch):
    """The late copy goes to the delay line (on a fake clock here), never waited for in put."""
    clock = FakeClock()
    monkeypatch.setattr(bus_module, "DelayLine", lambda send: DelayLine(send, clock=clock))
    bus, session = _bus(faults="dup=1/0.05; delay=0.05@award", seed=3)
    nobid = encode(NoBid(sender="r1", msg_id="m2", order_id="o", round=1, robot="r1"))
    try:
        assert bus.put("k", nobid)
        # put returned with the copy still held: the clock has not reached its due time
        assert session.puts == [("k", nobid)] and bus._delay_line is not None and len(bus._delay_line) == 1
        assert bus.sent == 1 and bus.duplicated == 1 and bus.delayed == 1
        clock.advance(0.05)  # the dup's delay is at most 0.05
        wait_until(lambda: len(session.puts) == 2, 5.0, "the late copy sent by the delay line")
        assert session.puts == [("k", nobid), ("k", nobid)]
    finally:
        bus.close()


def test_the_bus_reads_the_spec_from_the_environment(monkeypatch):
    monkeypatch.setenv(ENV, "drop=1")
    bus, session = _bus()
    assert bus.faults == parse_faults("drop=1")
    assert not bus.put("k", b"x") and bus.dropped == 1 and session.puts == []
    monkeypatch.setenv(ENV, "drop=2")
    with pytest.raises(BusError, match=r"TENDERNET_FAULTS: .*not in"):
        Bus(peer_config([], []))
    bus2, _ = _bus(faults=MessageFaults())  # an explicit spec beats the environment
    assert not bus2.faults
