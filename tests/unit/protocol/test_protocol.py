"""The wire: every message round-trips; garbage only ever raises WireError; keys are safe."""

from __future__ import annotations

import contextlib
import typing

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from tendernet.protocol import keys
from tendernet.protocol.messages import (
    PROTOCOL_VERSION,
    Award,
    Awarded,
    Bid,
    CallForBids,
    Cancel,
    Capabilities,
    Clock,
    Confirm,
    Contracts,
    CreditUpdate,
    Decline,
    DriveCommand,
    DriveEvent,
    DriveState,
    HeldContract,
    JobSpec,
    NoBid,
    Order,
    OrderState,
    Progress,
    Result,
    Wire,
    WireError,
    decode,
    encode,
    kind_of,
)

ids = st.from_regex(r"[A-Za-z0-9_.\-]{1,20}", fullmatch=True)
reals = st.floats(-1e6, 1e6, allow_nan=False)
nonneg = st.floats(0, 1e6, allow_nan=False)
counts = st.integers(0, 10_000)
jobs = st.builds(JobSpec, job_id=ids, kind=ids, at=st.tuples(reals, reals),
                 requires=st.dictionaries(ids, nonneg, max_size=3), service_s=st.floats(0, 86_400))
head = {"sender": ids, "msg_id": ids}
STRATEGIES = {
    Capabilities: st.builds(Capabilities, **head, robot=ids, capabilities=st.dictionaries(ids, nonneg, max_size=4),
                            speed=st.floats(0.01, 10), position=st.tuples(reals, reals)),
    Order: st.builds(Order, **head, order_id=ids, jobs=st.lists(jobs, max_size=4)),
    CallForBids: st.builds(CallForBids, **head, order_id=ids, round=counts, tenderer=ids,
                           pool=st.lists(jobs, max_size=3), pool_ids=st.lists(ids, max_size=3)),
    Bid: st.builds(Bid, **head, order_id=ids, round=counts, robot=ids, job_id=ids, bid=reals, new_cost=nonneg,
                   completion_s=nonneg, current_s=nonneg),
    NoBid: st.builds(NoBid, **head, order_id=ids, round=counts, robot=ids, current_s=nonneg,
                     reason=st.text(max_size=20), needs_jobs=st.booleans()),
    Award: st.builds(Award, **head, order_id=ids, round=counts, robot=ids, job=jobs),
    Confirm: st.builds(Confirm, **head, order_id=ids, round=counts, robot=ids, job_id=ids),
    Decline: st.builds(Decline, **head, order_id=ids, round=counts, robot=ids, job_id=ids),
    Awarded: st.builds(Awarded, **head, order_id=ids, round=counts,
                       awarded=st.dictionaries(ids, ids, min_size=1, max_size=4)),
    OrderState: st.builds(OrderState, **head, order_id=ids, tenderer=ids,
                          assigned=st.dictionaries(ids, ids, max_size=4), pool=st.lists(ids, max_size=4),
                          unassignable=st.lists(ids, max_size=2),
                          settled=st.booleans(), pending=st.dictionaries(ids, ids, max_size=2)),
    Cancel: st.builds(Cancel, **head, order_id=ids, robot=ids, job_id=ids),
    Progress: st.builds(Progress, **head, robot=ids, order_id=ids, job_id=ids,
                        state=st.sampled_from(["started", "arrived", "working"])),
    Result: st.builds(Result, **head, robot=ids, order_id=ids, job_id=ids, completed=st.booleans()),
    CreditUpdate: st.builds(CreditUpdate, **head, robot=ids, kind=ids, credit=nonneg),
    Contracts: st.builds(Contracts, **head, robot=ids, contracts=st.lists(
        st.builds(HeldContract, order_id=ids, job=jobs, tenderer=ids, done=st.booleans()), max_size=3),
        credit=st.dictionaries(ids, nonneg, max_size=2), tendering=st.lists(ids, max_size=2),
        executing=st.integers(0, 1)),
    DriveCommand: st.builds(DriveCommand, **head, robot=ids, cmd_id=ids,
                            action=st.sampled_from(["goto", "pick", "place", "cancel"]), x=reals, y=reals,
                            pieces=counts, job_id=st.one_of(st.just(""), ids)),
    DriveState: st.builds(DriveState, **head, robot=ids, t=nonneg, x=reals, y=reals, vx=reals, vy=reals,
                          mode=st.sampled_from(["idle", "moving", "dwell"]), cmd_id=st.text(max_size=20),
                          load=counts),
    DriveEvent: st.builds(DriveEvent, **head, robot=ids, cmd_id=ids,
                          kind=st.sampled_from(["arrived", "done", "cancelled", "rejected"]), t=nonneg,
                          detail=st.text(max_size=20)),
    Clock: st.builds(Clock, **head, t=nonneg, speedup=st.floats(0.01, 1e6)),
}
messages = st.one_of(*STRATEGIES.values())


def test_the_strategy_covers_every_message_on_the_wire():
    """A message added to ``Wire`` without a strategy here fails this test."""
    assert set(STRATEGIES) == set(typing.get_args(Wire))


@given(messages)
def test_every_message_round_trips(msg):
    assert decode(encode(msg)) == msg
    assert decode(encode(msg)).v == PROTOCOL_VERSION


@given(st.binary(max_size=200))
def test_garbage_only_raises_wire_error(data):
    with contextlib.suppress(WireError):
        decode(data)


@given(messages, st.integers(0, 40), st.integers(0, 255))
def test_corrupted_messages_only_raise_wire_error(msg, pos, byte):
    raw = bytearray(encode(msg))
    raw[pos % len(raw)] = byte
    with contextlib.suppress(WireError):
        decode(bytes(raw))


def test_version_mismatch_names_both_versions():
    raw = msgspec.msgpack.encode({"type": "confirm", "v": 99, "sender": "r2", "msg_id": "m",
                                  "order_id": "o", "round": 0, "robot": "r2", "job_id": "j"})
    with pytest.raises(WireError, match=r"version 99 from 'r2'.*speaks 1"):
        decode(raw)


def test_hostile_values_are_rejected():
    bad_bid = msgspec.msgpack.encode({"type": "bid", "v": 1, "sender": "r", "msg_id": "m", "order_id": "o",
                                      "round": 0, "robot": "r", "job_id": "j", "bid": float("nan"),
                                      "new_cost": 1.0, "completion_s": 1.0, "current_s": 0.0})
    with pytest.raises(WireError, match=r"invalid 'bid'.*\$\.bid"):
        decode(bad_bid)
    bad_id = msgspec.msgpack.encode({"type": "confirm", "v": 1, "sender": "r/../x", "msg_id": "m",
                                     "order_id": "o", "round": 0, "robot": "r", "job_id": "j"})
    with pytest.raises(WireError):
        decode(bad_id)
    assert kind_of(bad_id) == ("confirm", "r/../x")
    assert kind_of(b"\xff") == ("?", "?")


def test_oversized_calls_are_rejected_before_a_bidder_prices_them():
    job = {"job_id": "j", "at": [0.0, 0.0]}
    huge = msgspec.msgpack.encode({"type": "cfp", "v": 1, "sender": "t", "msg_id": "m", "order_id": "o",
                                   "round": 1, "tenderer": "t", "pool": [job] * 6000})
    with pytest.raises(WireError, match="pool"):
        decode(huge)


def test_keys_are_built_in_one_place_and_reject_wildcards():
    assert keys.alive("f1", "Robot1") == "tn/f1/from/Robot1/alive"
    assert keys.news("f1", "Robot2", "o-7") == "tn/f1/from/Robot2/news/o-7"
    assert keys.inbox("f1", "Robot1", "Robot2") == "tn/f1/from/Robot1/to/Robot2"
    assert keys.robot_of(keys.caps("f1", "qim02")) == "qim02"
    assert keys.robot_of("tn/f1/order/x") is None
    for bad in ("a/b", "*", "**", "", "x y"):
        with pytest.raises(ValueError, match="not a valid id"):
            keys.inbox("f1", "Robot1", bad)
        with pytest.raises(ValueError, match="not a valid id"):
            keys.inbox("f1", bad, "Robot1")


def test_every_key_a_principal_publishes_on_names_it_and_lies_in_its_space():
    """The ACL grants each certificate ``space_of(fleet, cn)``: every key a sender puts,
    declares or answers on must fall inside it, and name it (sender_of)."""
    f, me = "f1", "r1"
    own = [keys.alive(f, me), keys.caps(f, me), keys.contracts(f, me), keys.inbox(f, me, "r2"),
           keys.order(f, me, "o"), keys.news(f, me, "o"), keys.twin_cmd(f, me)]
    space = keys.space_of(f, me).removesuffix("**")
    for key in own:
        assert key.startswith(space) and keys.sender_of(key) == me, key
    for key in (keys.twin_state(f, me), keys.twin_event(f, me), keys.twin_clock(f), keys.twin_alive(f)):
        assert keys.sender_of(key) == keys.TWIN, key
    # the twin's token is not a robot's: no election counts it
    assert not keys.twin_alive(f).endswith("/alive")
