"""The bus's bounded event queue: a flood of messages is shed and counted, membership never.

No Zenoh session: a :class:`Bus` is built (which opens nothing), a fake session takes its
declarations, and the test calls the subscriber callback Zenoh would call, with fake samples.
"""

from __future__ import annotations

import zenoh

from tendernet.protocol.bus import Bus, BusEvent, peer_config


class _Payload:
    def __init__(self, data: bytes) -> None:
        self._data = data

    def to_bytes(self) -> bytes:
        return self._data


class _Sample:
    """What the bus reads of a zenoh.Sample: its key, payload and kind."""

    def __init__(self, key: str, payload: bytes = b"", kind: zenoh.SampleKind = zenoh.SampleKind.PUT) -> None:
        self.key_expr, self.payload, self.kind = key, _Payload(payload), kind


class _Liveliness:
    def __init__(self, session: _Session) -> None:
        self.session = session

    def declare_subscriber(self, pattern, callback, history=False):
        self.session.callbacks[pattern] = callback
        return _Entity()


class _Entity:
    def undeclare(self) -> None:
        pass


class _Session:
    """Keeps each declared callback by its key expression, so the test can play Zenoh."""

    def __init__(self) -> None:
        self.callbacks: dict[str, object] = {}

    def declare_subscriber(self, key, callback):
        self.callbacks[key] = callback
        return _Entity()

    def liveliness(self) -> _Liveliness:
        return _Liveliness(self)

    def close(self) -> None:
        pass


def _bus(max_queued: int) -> tuple[Bus, _Session]:
    bus = Bus(peer_config([], []), max_queued=max_queued, faults="")
    session = _Session()
    bus.session = session  # type: ignore[assignment]
    return bus, session


def _drain(bus: Bus) -> list[BusEvent]:
    out = []
    while not bus.events.empty():
        out.append(bus.events.get_nowait())
    return out


def test_a_full_event_queue_drops_and_counts_the_overflow():
    bus, session = _bus(max_queued=3)
    bus.subscribe("fleet/**")
    on_sample = session.callbacks["fleet/**"]
    for k in range(5):
        on_sample(_Sample(f"fleet/m{k}", f"{k}".encode()))
    assert bus.overflow == 2
    assert bus.events.qsize() == 3
    assert [(e.kind, e.key, e.payload) for e in _drain(bus)] == [
        ("msg", "fleet/m0", b"0"), ("msg", "fleet/m1", b"1"), ("msg", "fleet/m2", b"2")]  # the first ones kept
    on_sample(_Sample("fleet/m5", b"5"))  # room again: accepted, nothing more counted
    assert bus.overflow == 2 and [e.payload for e in _drain(bus)] == [b"5"]


def test_a_full_event_queue_still_takes_membership_events():
    bus, session = _bus(max_queued=2)
    bus.subscribe("fleet/**")
    bus.watch_liveliness("fleet/alive/**")
    on_sample, on_token = session.callbacks["fleet/**"], session.callbacks["fleet/alive/**"]
    for k in range(3):
        on_sample(_Sample(f"fleet/m{k}"))
    on_token(_Sample("fleet/alive/r1"))
    on_token(_Sample("fleet/alive/r2", kind=zenoh.SampleKind.DELETE))
    bus.wake()
    assert bus.overflow == 1  # only the message past the bound
    assert [(e.kind, e.key) for e in _drain(bus)] == [
        ("msg", "fleet/m0"), ("msg", "fleet/m1"), ("alive", "fleet/alive/r1"), ("gone", "fleet/alive/r2"), ("wake", "")]
