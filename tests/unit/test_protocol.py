"""The wire: every message round-trips; garbage only ever raises WireError; keys are safe."""

from __future__ import annotations

import contextlib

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
    Confirm,
    Contracts,
    CreditUpdate,
    Decline,
    HeldContract,
    JobSpec,
    NoBid,
    Order,
    Progress,
    Result,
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
                 requires=st.dictionaries(ids, nonneg, max_size=3), service_s=nonneg)
head = {"sender": ids, "msg_id": ids}
messages = st.one_of(
    st.builds(Capabilities, **head, robot=ids, capabilities=st.dictionaries(ids, nonneg, max_size=4),
              speed=st.floats(0.01, 10), position=st.tuples(reals, reals)),
    st.builds(Order, **head, order_id=ids, jobs=st.lists(jobs, max_size=4)),
    st.builds(CallForBids, **head, order_id=ids, round=counts, tenderer=ids, pool=st.lists(jobs, max_size=3)),
    st.builds(Bid, **head, order_id=ids, round=counts, robot=ids, job_id=ids, bid=reals, new_cost=nonneg,
              completion_s=nonneg, current_s=nonneg),
    st.builds(NoBid, **head, order_id=ids, round=counts, robot=ids, current_s=nonneg, reason=st.text(max_size=20)),
    st.builds(Award, **head, order_id=ids, round=counts, robot=ids, job=jobs),
    st.builds(Confirm, **head, order_id=ids, round=counts, robot=ids, job_id=ids),
    st.builds(Decline, **head, order_id=ids, round=counts, robot=ids, job_id=ids),
    st.builds(Awarded, **head, order_id=ids, round=counts, robot=ids, job_id=ids),
    st.builds(Cancel, **head, order_id=ids, robot=ids, job_id=ids),
    st.builds(Progress, **head, robot=ids, order_id=ids, job_id=ids,
              state=st.sampled_from(["started", "arrived", "working"])),
    st.builds(Result, **head, robot=ids, order_id=ids, job_id=ids, completed=st.booleans()),
    st.builds(CreditUpdate, **head, robot=ids, kind=ids, credit=nonneg),
    st.builds(Contracts, **head, robot=ids, contracts=st.lists(
        st.builds(HeldContract, order_id=ids, job=jobs, tenderer=ids, done=st.booleans()), max_size=3)),
)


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
    assert keys.alive("f1", "Robot1") == "tn/f1/robot/Robot1/alive"
    assert keys.reply("f1", "o-7") == "tn/f1/tender/o-7/reply"
    assert keys.robot_of(keys.caps("f1", "qim02")) == "qim02"
    assert keys.robot_of("tn/f1/order/x") is None
    for bad in ("a/b", "*", "**", "", "x y"):
        with pytest.raises(ValueError, match="not a valid id"):
            keys.inbox("f1", bad)
