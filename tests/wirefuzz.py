"""Seeded fuzz inputs for the wire decoder (issue 9), shared by the fast unit sample and the slow campaign.

Every input is derived from one seed, so a failing one is reproduced by its index:
``list(inputs(seed, n))[k]``.  Families (each about as likely):

* random bytes of random length;
* bit flips and truncations of valid encoded messages of every Wire type;
* field mutations: one field of a valid message replaced by a wrong type, a huge or
  negative number, NaN or an infinity, a huge string or list, a deep structure;
* deep nesting of arrays and maps (100, 1000, 10000 levels), alone, under an unknown
  field of a valid message, and under a known one.

:func:`run` decodes each and counts escapes: anything but a valid message or a
:class:`~tendernet.protocol.messages.WireError` (and any exception of ``kind_of``).
"""

from __future__ import annotations

import random
import time
import typing
from collections.abc import Iterator
from dataclasses import dataclass, field

import msgspec

from tendernet.protocol.messages import (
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
    Msg,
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

H = {"sender": "r1", "msg_id": "r1.1"}
JOB = JobSpec(job_id="t1", kind="move", at=(1.5, -2.0), requires={"payload": 3.0}, service_s=2.0, pieces=2)


def samples() -> list[Msg]:
    """One valid message of every Wire type (the test checks none is missing)."""
    return [
        Capabilities(**H, robot="r1", capabilities={"move": 1.0}, speed=1.2, position=(0.0, 1.0), sees=["r1", "r2"]),
        Order(**H, order_id="o1", jobs=[JOB, JobSpec(job_id="t2", at=(3.0, 4.0))]),
        CallForBids(**H, order_id="o1", round=3, tenderer="r1", pool=[JOB]),
        CallForBids(**H, order_id="o1", round=4, tenderer="r1", pool_ids=["t1", "t2"]),
        Bid(**H, order_id="o1", round=3, robot="r1", job_id="t1", bid=-2.5, new_cost=4.0, completion_s=9.0,
            current_s=1.0),
        NoBid(**H, order_id="o1", round=3, robot="r1", current_s=1.0, reason="busy"),
        Award(**H, order_id="o1", round=3, robot="r2", job=JOB),
        Confirm(**H, order_id="o1", round=3, robot="r2", job_id="t1"),
        Decline(**H, order_id="o1", round=3, robot="r2", job_id="t1", reason="full"),
        Awarded(**H, order_id="o1", round=3, awarded={"t1": "r2", "t2": "r3"}),
        OrderState(**H, order_id="o1", tenderer="r1", assigned={"t1": "r2"}, pool=["t2"], unassignable=["t3"],
                   settled=True, pending={"t2": "r3"}),
        Cancel(**H, order_id="o1", job_id="t1", robot="r2"),
        Progress(**H, robot="r2", order_id="o1", job_id="t1", state="arrived"),
        Result(**H, robot="r2", order_id="o1", job_id="t1", completed=True),
        CreditUpdate(**H, robot="r2", kind="move", credit=7.5),
        Contracts(**H, robot="r1", contracts=[HeldContract(order_id="o1", job=JOB, tenderer="r3", done=True)],
                  credit={"move": 5.0}, tendering=["o1"], executing=1, bad_in={"tn/f/order/x": 3}),
        DriveCommand(**H, robot="r1", cmd_id="c1", action="goto", x=1.0, y=2.0, pieces=0, job_id="t1"),
        DriveState(**H, robot="r1", t=1.0, x=1.0, y=2.0, vx=0.1, mode="moving", cmd_id="c1", load=1),
        DriveEvent(**H, robot="r1", cmd_id="c1", kind="arrived", t=2.0, detail=""),
        Clock(**H, t=3.0, speedup=10.0),
    ]


def wire_types() -> set[type]:
    return set(typing.get_args(Wire))


DEPTHS = (100, 1000, 10_000)


def deep(rng: random.Random, depth: int) -> bytes:
    """A msgpack value nested ``depth`` deep: arrays, maps, or a mix."""
    style = rng.randrange(3)
    if style == 0:
        return b"\x91" * depth + b"\xc0"
    if style == 1:
        return b"\x81\xa1k" * depth + b"\xc0"
    return b"".join(rng.choice((b"\x91", b"\x81\xa1k", b"\xdc\x00\x01", b"\xde\x00\x01\xa1k"))
                    for _ in range(depth)) + b"\x01"


def _with_field(good: bytes, name: bytes, value: bytes) -> bytes:
    """``good`` (a fixmap or map16 message) with one more entry, raw: ``name`` -> ``value``."""
    entry = bytes([0xA0 + len(name)]) + name + value
    if 0x80 <= good[0] < 0x8F:
        return bytes([good[0] + 1]) + good[1:] + entry
    if good[0] == 0x8F:  # 15 entries: one more needs a map16 header
        return b"\xde" + (16).to_bytes(2, "big") + good[1:] + entry
    assert good[0] == 0xDE
    return b"\xde" + (int.from_bytes(good[1:3], "big") + 1).to_bytes(2, "big") + good[3:] + entry


def _mutant_values(rng: random.Random) -> list[object]:
    return [None, True, -1, 0, 2**63 - 1, -(2**63), 2**64 - 1, 1e308, -1e308, float("nan"), float("inf"),
            float("-inf"), 5e-324, "", "x" * rng.choice((129, 10_000, 100_000)), "r/../x", "\u00e9\u4e2d",
            b"\x00\xff", [], [1] * rng.choice((10, 10_000)), {}, {"a": 1}, {str(k): k for k in range(300)},
            [[[[1]]]], {"type": "cfp"}, 1.5, -0.0]


def inputs(seed: int, n: int) -> Iterator[tuple[str, bytes]]:
    """``n`` seeded fuzz inputs, each with the name of its family."""
    rng = random.Random(seed)
    encoded = [encode(m) for m in samples()]
    plain = [msgspec.msgpack.decode(e) for e in encoded]
    for _ in range(n):
        family = rng.randrange(6)
        if family == 0:
            size = rng.choice((0, 1, 2, 5, 16, 64, 256, 1024))
            yield "random", rng.randbytes(size)
        elif family == 1:
            data = bytearray(rng.choice(encoded))
            for _ in range(rng.randint(1, 8)):
                k = rng.randrange(len(data) * 8)
                data[k // 8] ^= 1 << (k % 8)
            yield "bitflip", bytes(data)
        elif family == 2:
            data = rng.choice(encoded)
            cut = rng.randrange(len(data))
            yield "truncate", data[:cut] if rng.random() < 0.8 else data[cut:]
        elif family == 3:
            doc = dict(rng.choice(plain))
            name = rng.choice(list(doc))
            doc[name] = rng.choice(_mutant_values(rng))
            if rng.random() < 0.2:  # and sometimes a second one, or an unknown field
                doc[rng.choice((rng.choice(list(doc)), "extra"))] = rng.choice(_mutant_values(rng))
            yield "mutate", msgspec.msgpack.encode(doc)
        elif family == 4:
            yield "deep", deep(rng, rng.choice(DEPTHS))
        else:
            good = rng.choice(encoded)
            where = rng.choice((b"extra", b"pool", b"jobs", b"assigned", b"capabilities", b"type", b"sender"))
            yield "deep-field", _with_field(good, where, deep(rng, rng.choice(DEPTHS)))


@dataclass
class Report:
    inputs: int = 0
    accepted: int = 0
    rejected: int = 0
    escapes: list[tuple[int, str, str]] = field(default_factory=list)  # (index, family, exception)
    seconds: float = 0.0
    bytes: int = 0

    def line(self) -> str:
        return (f"{self.inputs} inputs, {self.accepted} valid, {self.rejected} WireError, {len(self.escapes)} escapes; "
                f"{self.inputs / self.seconds:,.0f} inputs/s, {self.bytes / self.seconds / 1e6:.1f} MB/s decoded "
                f"(generation excluded)")


def run(seed: int, n: int) -> Report:
    """Decode ``n`` seeded inputs; anything but a message or WireError is an escape."""
    types = wire_types()
    report = Report()
    for k, (family, data) in enumerate(inputs(seed, n)):
        report.inputs += 1
        report.bytes += len(data)
        t0 = time.perf_counter()
        try:
            msg = decode(data)
        except WireError:
            report.rejected += 1
        except KeyboardInterrupt:
            raise
        except BaseException as exc:  # counting what escapes is the point
            report.escapes.append((k, family, f"decode: {type(exc).__name__}: {str(exc)[:100]}"))
        else:
            if type(msg) not in types:
                report.escapes.append((k, family, f"decode returned {type(msg).__name__}"))
            else:
                report.accepted += 1
        try:
            kind_of(data)
        except KeyboardInterrupt:
            raise
        except BaseException as exc:
            report.escapes.append((k, family, f"kind_of: {type(exc).__name__}"))
        report.seconds += time.perf_counter() - t0
    return report
