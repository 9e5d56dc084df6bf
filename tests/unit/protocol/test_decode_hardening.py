"""Issue 9, item 1: every decode path answers hostile bytes with its own error, never a traceback.

A msgpack payload nested ~1000 levels deep made msgspec raise ``RecursionError``; the
same nesting in a JSON file did too.  Each path below is fed deep nesting (and a few
other shapes) and must answer with its one error type, or drop the message and go on.
"""

from __future__ import annotations

import logging
import queue

import msgspec
import pytest

from tendernet.protocol.errors import TendernetError
from tendernet.protocol.messages import (
    MAX_JOBS,
    MAX_MESSAGE_BYTES,
    MAX_NESTING,
    CallForBids,
    Confirm,
    Contracts,
    DriveState,
    HeldContract,
    JobSpec,
    WireError,
    decode,
    encode,
    kind_of,
    nesting_exceeds,
)
from tendernet.protocol.types import MAX_STOPS, Stop

DEPTHS = (100, 1000, 10_000, 100_000)


def deep_array(depth: int) -> bytes:
    return b"\x91" * depth + b"\xc0"


def deep_map(depth: int) -> bytes:
    return b"\x81\xa1a" * depth + b"\xc0"


def deep_in_unknown_field(depth: int) -> bytes:
    """A valid Confirm with one extra field nested ``depth`` deep: msgspec skips it recursively."""
    good = msgspec.msgpack.encode({"type": "confirm", "v": 1, "sender": "r2", "msg_id": "m", "order_id": "o",
                                   "round": 0, "robot": "r1", "job_id": "j"})
    return bytes([good[0] + 1]) + good[1:] + b"\xa4junk" + deep_array(depth)  # fixmap: one more entry


DEEP = [pytest.param(f(d), id=f"{f.__name__}-{d}") for f in (deep_array, deep_map, deep_in_unknown_field)
        for d in DEPTHS]


@pytest.mark.parametrize("data", DEEP)
def test_deep_nesting_is_a_wire_error_and_kind_of_never_raises(data):
    with pytest.raises(WireError):
        decode(data)
    assert kind_of(data) == ("?", "?")
    assert nesting_exceeds(data)


@pytest.mark.parametrize("data", [deep_map(1000), deep_in_unknown_field(1000)])
def test_a_one_kilobyte_deep_message_never_reaches_msgspec(data, monkeypatch):
    import tendernet.protocol.messages as messages

    class Refuse:
        def decode(self, data):
            raise AssertionError("msgspec was asked")

    monkeypatch.setattr(messages, "_DECODER", Refuse())
    monkeypatch.setattr(messages, "_HEADER", Refuse())
    assert len(data) <= messages.SCAN_MAX_BYTES
    with pytest.raises(WireError, match="nested more than"):
        decode(data)
    assert kind_of(data) == ("?", "?")


def test_a_large_deep_message_says_it_is_nested_too_deep():
    """Above the scan bound msgspec's own limit stops it; the error names the cause, not the
    Python exception (a log line reading RecursionError looks like a crash to an operator)."""
    with pytest.raises(WireError, match="nested too deep") as info:
        decode(deep_map(10_000))
    assert "RecursionError" not in str(info.value)


def test_nesting_just_within_the_bound_still_decodes_when_valid():
    good = msgspec.msgpack.encode({"type": "confirm", "v": 1, "sender": "r2", "msg_id": "m", "order_id": "o",
                                   "round": 0, "robot": "r1", "job_id": "j"})
    extra = bytes([good[0] + 1]) + good[1:] + b"\xa4junk" + deep_array(MAX_NESTING - 1)
    assert isinstance(decode(extra), Confirm)  # a newer peer's nested field is tolerated
    assert not nesting_exceeds(extra) and nesting_exceeds(extra, MAX_NESTING - 1)


@pytest.mark.parametrize("data", [
    b"\xdd\xff\xff\xff\xff",  # an array claiming 2^32 - 1 elements
    b"\xdf\xff\xff\xff\xff",  # a map claiming 2^32 - 1 pairs
    b"\xdb\xff\xff\xff\xff",  # a string claiming 4 GiB
    b"\x81\xa4type\xa3cfp\xa1v\xcf" + b"\xff" * 8,  # v = 2^64 - 1
    b"\x82\xa4type\xd9\x03\xff\xfe\xfd\xa6sender\xa1x",  # not UTF-8
    b"", b"\xc1", b"\x00",
])
def test_hostile_shapes_are_wire_errors(data):
    with pytest.raises(WireError):
        decode(data)
    kind_of(data)


def test_not_even_bytes_is_a_wire_error():
    for thing in (None, 3, "text", [1]):
        with pytest.raises(WireError):
            decode(thing)  # type: ignore[arg-type]
        assert kind_of(thing) == ("?", "?")  # type: ignore[arg-type]


def test_a_message_above_the_size_bound_is_refused_before_decoding():
    big = b"\xc4\x00" + b"\x00" * MAX_MESSAGE_BYTES  # cheap to build, refused by its length alone
    with pytest.raises(WireError, match="bytes"):
        decode(big)


def _max_job(i: int) -> JobSpec:
    """A job with every field at its schema maximum (128-character ids, 64 requirements, 32 stops)."""
    reqs = {f"{k:03d}".ljust(128, "x"): 1e12 for k in range(64)}
    stops = [Stop(at=(-1e12 + 0.1, -1e12 + 0.1), service_s=1e12 - 0.1, pieces=10_000)] * MAX_STOPS
    return JobSpec(job_id=f"{i:05d}".ljust(128, "j"), kind="k" * 128, at=(-1e12 + 0.1, -1e12 + 0.1),
                   requires=reqs, service_s=1e12 - 0.1, pieces=10_000, stops=stops)


def test_the_size_bound_admits_the_largest_call_for_bids_and_contracts_the_schema_allows():
    """Measured from one maximal job (a full one is 46 MB and slow to build): MAX_JOBS of them fit."""
    one = len(encode(_max_job(0)))
    cfp = encode(CallForBids(sender="s" * 128, msg_id="m" * 128, order_id="o" * 128, round=2**31,
                             tenderer="t" * 128, pool=[_max_job(0)]))
    held = encode(HeldContract(order_id="o" * 128, job=_max_job(0), tenderer="t" * 128, done=True))
    assert len(cfp) + (MAX_JOBS - 1) * one + 5 <= MAX_MESSAGE_BYTES
    contracts = encode(Contracts(sender="s" * 128, msg_id="m" * 128, robot="r" * 128, contracts=[]))
    assert len(contracts) + MAX_JOBS * len(held) + 5 <= MAX_MESSAGE_BYTES
    assert MAX_MESSAGE_BYTES <= 128 * 1024 * 1024  # and it is a bound, not Zenoh's 1 GiB


def test_valid_messages_of_every_size_are_not_mistaken_for_deep_ones():
    for n in (0, 1, 10, 200, 2000):
        jobs = [JobSpec(job_id=f"t{i}", at=(float(i), 1.0), requires={"a": 1.0, "b": 2.0}) for i in range(n)]
        cfp = CallForBids(sender="r1", msg_id="m", order_id="o", round=1, tenderer="r1", pool=jobs)
        assert decode(encode(cfp)) == cfp


# --- every other decode path --------------------------------------------------------------


def test_the_twin_driver_drops_deep_nesting():
    from tendernet.agent.drivers.twin import _decode

    for d in DEPTHS:
        assert _decode(deep_map(d)) is None
    state = DriveState(sender="twin", msg_id="m", robot="r1", t=0.0, x=0.0, y=0.0)
    assert _decode(encode(state)) == state


class _QueueBus:
    """Just the event queue of a bus, with puts recorded."""

    def __init__(self, payloads: list[bytes], key: str = "tn/x/any") -> None:
        from tendernet.protocol.bus import BusEvent

        self.events: queue.Queue = queue.Queue()
        for p in payloads:
            self.events.put(BusEvent("msg", key, p))
        self.puts: list[tuple[str, bytes]] = []

    def put(self, key: str, payload: bytes) -> bool:
        self.puts.append((key, payload))
        return True


def test_the_twin_server_drops_deep_commands_and_goes_on(caplog):
    from tendernet.protocol.badlog import BadMessages
    from tendernet.sim2d.server import TwinServer

    server = TwinServer.__new__(TwinServer)
    server.bad = BadMessages(logging.getLogger("tendernet.twin"), what="dropping bad drive command")
    applied = []
    server._apply = lambda cmd, tr: applied.append(cmd)  # type: ignore[method-assign]
    bus = _QueueBus([deep_array(d) for d in DEPTHS] + [deep_map(d) for d in DEPTHS] + [b"\xc1"])
    with caplog.at_level(logging.WARNING, "tendernet.twin"):
        server._take_commands(bus)  # type: ignore[arg-type]
    assert applied == [] and bus.events.empty()
    assert all(len(r.getMessage()) < 400 for r in caplog.records)


def test_the_feeder_drops_deep_news_and_replies():
    from tendernet.agent.runtime.feeder import FleetClient

    client = FleetClient.__new__(FleetClient)
    client.states, client.caps = {}, {}
    client.bus = _QueueBus([deep_array(d) for d in DEPTHS] + [deep_map(d) for d in DEPTHS])  # type: ignore[assignment]
    client.pump()
    assert client.states == {} and client.caps == {}


def _deep_json(depth: int, field: str) -> bytes:
    return b'{"' + field.encode() + b'": ' + b"[" * depth + b"]" * depth + b"}"


@pytest.mark.parametrize("depth", [1000, 100_000])
@pytest.mark.parametrize("field", ["robots", "unknown_field", "tasks"])
def test_deep_instance_and_plan_files_are_one_line_instance_errors(depth, field):
    from tendernet.protocol.instance import Instance, InstanceError, decode_instance, decode_plan

    with pytest.raises(InstanceError) as info:
        decode_instance(_deep_json(depth, field))
    assert "\n" not in str(info.value) and len(str(info.value)) < 400
    inst = Instance(name="x", robots=[], tasks=[])
    with pytest.raises(InstanceError):
        decode_plan(_deep_json(depth, "routes"), inst)
    with pytest.raises(InstanceError):
        decode_plan(_deep_json(depth, "unknown"), inst)


def test_deep_nesting_in_an_instance_file_is_one_cli_line(capsys, tmp_path):
    from tendernet.agent.cli import main

    path = tmp_path / "deep.json"
    path.write_bytes(_deep_json(100_000, "unknown_field"))
    code = main(["plan", str(path)])
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2, err
    assert len(lines) == 1 and lines[0].startswith("tendernet: error:") and "deep.json" in lines[0], err


@pytest.mark.parametrize("depth", [1000, 100_000])
def test_deep_layout_files_are_layout_errors(depth):
    from tendernet.sim2d.layout import LayoutError, decode_layout

    for field in ("obstacles", "unknown_field", "name"):
        with pytest.raises(LayoutError):
            decode_layout(_deep_json(depth, field))


@pytest.mark.parametrize("depth", [1000, 100_000])
def test_deep_twin_logs_are_twinlog_errors(tmp_path, depth):
    from tendernet.protocol.twinlog import TwinLogError, read_events, read_record

    path = tmp_path / "log"
    path.write_bytes(_deep_json(depth, "unknown_field") + b"\n")
    with pytest.raises(TwinLogError):
        read_events(path)
    with pytest.raises(TwinLogError):
        read_record(path)


@pytest.mark.parametrize("depth", [1000, 100_000])
def test_deep_fleet_files_are_fleet_errors(tmp_path, depth):
    from tendernet.protocol.fleet import FleetError, load_fleet

    path = tmp_path / "fleet.json"
    path.write_bytes(_deep_json(depth, "unknown_field"))
    with pytest.raises(FleetError):
        load_fleet(path)
    path = tmp_path / "fleet.toml"
    path.write_text("x = " + "[" * depth + "]" * depth + "\n")
    with pytest.raises(TendernetError):
        load_fleet(path)
