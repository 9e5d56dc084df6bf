"""Every message on the wire: frozen msgspec Structs in one tagged union, ``Wire``.

Evolution rules: a new field gets a default; fields are never re-typed or re-ordered;
``PROTOCOL_VERSION`` goes up when a message changes meaning.  Handling is idempotent by
what a message is about (``order_id``, ``job_id``, ``round``): a duplicate or late
message for a round already past changes nothing.  ``msg_id`` is unique per sender and
serves tracing and logs.

Only :func:`encode` and :func:`decode` name the codec.  ``decode`` validates types and
ranges and checks the protocol version; anything undecodable raises :class:`WireError`,
which the runtime counts and logs, never lets into the agent loop.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from tendernet.protocol.errors import TendernetError
from tendernet.protocol.types import Count, Finite, Id, NonNegative, Point, Quantities, ServiceTime

PROTOCOL_VERSION = 1
MAX_JOBS = 5000  # per order / call for bids: bounds what a hostile message can make a bidder price



class WireError(TendernetError, ValueError):
    """A message that cannot be decoded, is invalid, or speaks another protocol version."""


class Msg(msgspec.Struct, frozen=True, kw_only=True, tag_field="type", forbid_unknown_fields=False):
    """Common header of every message.

    Unknown fields are tolerated on purpose: a peer running a newer minor revision may
    add a field (with a default, by the evolution rules), and an older peer must still
    understand the rest rather than drop the message.
    """

    v: int = PROTOCOL_VERSION
    sender: Id
    msg_id: Id


class JobSpec(msgspec.Struct, frozen=True, kw_only=True):
    """JobDescription + JobRequirement of section 3.1: what a task is and what it needs.

    Bounded as an instance's task is (``types``: coordinates, requirement values and
    count, service time), so an order the instance format would refuse is refused here too.
    """

    job_id: Id
    kind: Id = "move"
    at: Point
    requires: Quantities = {}
    service_s: ServiceTime = 0.0
    pieces: Annotated[int, msgspec.Meta(ge=0, le=10_000)] = 1  # items the arm picks or places here


# --- membership -----------------------------------------------------------------------

class Capabilities(Msg, frozen=True, tag="caps"):
    """A robot announces itself on joining and on change (section 3.1's capability table)."""

    robot: Id
    capabilities: Annotated[dict[Id, NonNegative], msgspec.Meta(max_length=64)]
    speed: Annotated[float, msgspec.Meta(gt=0, le=100)]
    position: tuple[Finite, Finite]
    # the robots whose liveliness tokens this one sees (itself included), so that a feeder
    # can wait until every peer sees every peer before the first order (bounded, like all input)
    sees: Annotated[list[Id], msgspec.Meta(max_length=1024)] = []


# --- orders and tenders ---------------------------------------------------------------

class Order(Msg, frozen=True, tag="order"):
    """An order from a feeder: a set of jobs, tendered by exactly one tenderer."""

    order_id: Id
    jobs: Annotated[list[JobSpec], msgspec.Meta(max_length=MAX_JOBS)]


class CallForBids(Msg, frozen=True, tag="cfp"):
    """The tenderer's contract document for one round: the task pool it still holds."""

    order_id: Id
    round: Count
    tenderer: Id
    pool: Annotated[list[JobSpec], msgspec.Meta(max_length=MAX_JOBS)]


class Bid(Msg, frozen=True, tag="bid"):
    """A bidder's minimum (15) over its bid pool, with what the tenderer needs for (16)."""

    order_id: Id
    round: Count
    robot: Id
    job_id: Id
    bid: Finite  # formula (14)
    new_cost: NonNegative  # C(i, S + t_j)
    completion_s: NonNegative  # time to finish S_i + t_j, for (16)
    current_s: NonNegative  # time to finish S_i as it stands, for D(r, S) of (16)


class NoBid(Msg, frozen=True, tag="nobid"):
    """An explicit no-bid, so a round can close without waiting for its deadline."""

    order_id: Id
    round: Count
    robot: Id
    current_s: NonNegative = 0.0
    reason: str = ""


class Award(Msg, frozen=True, tag="award"):
    order_id: Id
    round: Count
    robot: Id
    job: JobSpec


class Confirm(Msg, frozen=True, tag="confirm"):
    order_id: Id
    round: Count
    robot: Id
    job_id: Id


class Decline(Msg, frozen=True, tag="decline"):
    order_id: Id
    round: Count
    robot: Id
    job_id: Id
    reason: str = ""


class Awarded(Msg, frozen=True, tag="awarded"):
    """Tells all bidders a job left the pool, so they drop it from their bid pools."""

    order_id: Id
    round: Count
    job_id: Id
    robot: Id


class OrderState(Msg, frozen=True, tag="state"):
    """The tenderer's truth about an order, repeated while it changes: who holds what.

    A robot holding a job of this order that the state gives to someone else drops it,
    which heals a cancel lost on the way.
    """

    order_id: Id
    tenderer: Id
    assigned: dict[Id, Id]  # job -> robot
    pool: list[Id]  # jobs still being tendered
    unassignable: list[Id] = []
    settled: bool = False  # allocated and improved: this plan stands unless a robot is lost
    pending: dict[Id, Id] = {}  # job -> robot an award is out to (it may hold it already)


class Cancel(Msg, frozen=True, tag="cancel"):
    """The tenderer withdraws a contract (e.g. to re-tender it)."""

    order_id: Id
    job_id: Id
    robot: Id


# --- execution and feedback -----------------------------------------------------------

class Progress(Msg, frozen=True, tag="progress"):
    robot: Id
    order_id: Id
    job_id: Id
    state: Literal["started", "arrived", "working"]


class Result(Msg, frozen=True, tag="result"):
    """Execution feedback for (7)."""

    robot: Id
    order_id: Id
    job_id: Id
    completed: bool


class CreditUpdate(Msg, frozen=True, tag="credit"):
    """Formula (7) applied by the tenderer: the robot's new credit for a task kind."""

    robot: Id
    kind: Id
    credit: NonNegative


# --- the driver <-> body link (the twin today, a real robot's bridge later) -------------

class DriveCommand(Msg, frozen=True, tag="drive"):
    robot: Id
    cmd_id: Id
    action: Literal["goto", "pick", "place", "cancel"]
    x: Finite = 0.0
    y: Finite = 0.0
    pieces: Count = 0
    job_id: Annotated[str, msgspec.Meta(max_length=128)] = ""  # the contract served (for the twin's log)


class DriveState(Msg, frozen=True, tag="drive_state"):
    robot: Id
    t: NonNegative  # the body's clock (simulated seconds for the twin)
    x: Finite
    y: Finite
    vx: Finite = 0.0
    vy: Finite = 0.0
    mode: Literal["idle", "moving", "dwell"] = "idle"
    cmd_id: str = ""
    load: Count = 0


class DriveEvent(Msg, frozen=True, tag="drive_event"):
    """A command finished: ``arrived`` (goto), ``done`` (pick / place), ``cancelled``, ``rejected``."""

    robot: Id
    cmd_id: Id
    kind: Literal["arrived", "done", "cancelled", "rejected"]
    t: NonNegative
    detail: str = ""


class Clock(Msg, frozen=True, tag="clock"):
    t: NonNegative
    speedup: Annotated[float, msgspec.Meta(gt=0, le=1e6)]


# --- recovery ---------------------------------------------------------------------------

class HeldContract(msgspec.Struct, frozen=True, kw_only=True):
    order_id: Id
    job: JobSpec
    tenderer: Id
    done: bool = False


class Contracts(Msg, frozen=True, tag="contracts"):
    """A robot's answer to "what do you hold?": its contracts, in execution order."""

    robot: Id
    contracts: list[HeldContract]
    credit: dict[Id, NonNegative] = {}  # this robot's credit per task kind, as last announced
    tendering: list[Id] = []  # orders this robot is the tenderer of
    executing: Count = 0  # 1 if the first open contract is being executed (it cannot move)


Wire = (Capabilities | Order | CallForBids | Bid | NoBid | Award | Confirm | Decline | Awarded
        | OrderState | Cancel | Progress | Result | CreditUpdate | Contracts | DriveCommand | DriveState
        | DriveEvent | Clock)

_ENCODER = msgspec.msgpack.Encoder()
_DECODER = msgspec.msgpack.Decoder(Wire)


class _Header(msgspec.Struct):
    v: int = -1
    type: str = "?"
    sender: str = "?"


_HEADER = msgspec.msgpack.Decoder(_Header)


def encode(msg: Msg) -> bytes:
    return _ENCODER.encode(msg)


def decode(data: bytes) -> Msg:
    """Decode and validate one message; :class:`WireError` says what is wrong."""
    try:
        msg = _DECODER.decode(data)
    except msgspec.DecodeError as exc:
        try:
            head = _HEADER.decode(data)
        except msgspec.DecodeError:
            raise WireError(f"undecodable message: {exc}") from None
        if head.v != PROTOCOL_VERSION:
            raise WireError(f"protocol version {head.v} from {head.sender!r}; this agent speaks "
                            f"{PROTOCOL_VERSION}") from None
        raise WireError(f"invalid {head.type!r} message from {head.sender!r}: {exc}") from None
    if msg.v != PROTOCOL_VERSION:
        raise WireError(f"protocol version {msg.v} from {msg.sender!r}; this agent speaks {PROTOCOL_VERSION}")
    return msg  # NaN and infinities already fail the range constraints


def kind_of(data: bytes) -> tuple[str, str]:
    """Best-effort (type, sender) of a raw message, for counting bad ones per sender and kind."""
    try:
        head = _HEADER.decode(data)
    except msgspec.DecodeError:
        return "?", "?"
    return str(head.type)[:32], str(head.sender)[:64]
