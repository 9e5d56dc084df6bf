"""Every message on the wire: frozen msgspec Structs in one tagged union, ``Wire``.

Evolution rules: a new field gets a default; fields are never re-typed or re-ordered;
``PROTOCOL_VERSION`` goes up when a message changes meaning.  Handling is idempotent by
what a message is about (``order_id``, ``job_id``, ``round``): a duplicate or late
message for a round already past changes nothing.  ``msg_id`` is unique per sender and
serves tracing and logs.

Only :func:`encode` and :func:`decode` name the codec.  ``decode`` validates types and
ranges and checks the protocol version; anything undecodable raises :class:`WireError`,
which the runtime counts and logs, never lets into the agent loop.

Decoding is hardened against hostile bytes (issue 9): :func:`decode` raises
:class:`WireError` and nothing else, whatever it is given, and :func:`kind_of` never
raises.  Two bounds are checked before msgspec sees the bytes: the size
(:data:`MAX_MESSAGE_BYTES`) and the nesting depth of msgpack containers
(:data:`MAX_NESTING`, by :func:`nesting_exceeds`, on payloads up to
:data:`SCAN_MAX_BYTES`, where the walk is cheap).  The depth bound matters because
msgspec skips an unknown field recursively: a ~1 KB payload nested 1000 levels deep
raised ``RecursionError``, and how deep a message could be nested before that happened
depended on how deep the caller's stack was.  With the bound, such a payload never
reaches msgspec; a larger deep one still ends in msgspec's RecursionError, mapped to
:class:`WireError` like every other exception.
"""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from tendernet.protocol.errors import TendernetError
from tendernet.protocol.types import Count, Finite, Id, NonNegative, Point, Quantities, ServiceTime, Stops

PROTOCOL_VERSION = 1
MAX_JOBS = 5000  # per order / call for bids: bounds what a hostile message can make a bidder price
# The largest payload decoded at all; anything larger is refused before msgspec reads a
# byte.  Measured (tests/unit/protocol/test_decode_hardening.py checks it): a CallForBids or Order of
# MAX_JOBS jobs with every field at its schema maximum (128-character ids, 64 requirements
# of 128-character names per job) encodes to 46.2 MB, a Contracts answer holding MAX_JOBS
# such contracts to 47.6 MB; realistic ones are far smaller (5000 paper-style jobs: 0.5 MB;
# 128-character ids with 4 requirements: 4.5 MB).  64 MiB admits every message the schema
# admits for an order of MAX_JOBS jobs, with headroom, and still stops Zenoh's default
# (a 1 GiB message) from reaching the decoder.
MAX_MESSAGE_BYTES = 64 * 1024 * 1024
# Deepest msgpack container nesting decoded.  The deepest message of this protocol is a
# Contracts answer: message > contracts list > contract > job > requires / at = 5 levels.
# 32 leaves room for fields a newer peer may add, and is far below the ~1000 levels at
# which msgspec's recursion runs out of Python stack.
MAX_NESTING = 32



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
    # per-sender sequence number, stamped when the message is sent (protocol/replay.py):
    # a receiver drops a replay or a duplicate of a message it already had; 0 = unstamped
    seq: Annotated[int, msgspec.Meta(ge=0, le=2**63 - 1)] = 0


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
    stops: Stops = []  # further points after `at`; the job ends at the last one (types.Stop)
    # the customer order this job serves (docs/order-format.md), when a feeder batched several
    # into one fleet order: observers (``top``) follow customer orders by it; None: not one
    customer: Id | None = None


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
    # state of charge, 0..1 (protocol/energy.py), when the fleet has a [battery]; None: not measured
    soc: Annotated[float, msgspec.Meta(ge=0, le=1)] | None = None
    # carrying goods (inside a job with stops); None: 2/3 of speed (Table 7), as the twin drives
    speed_loaded: Annotated[float, msgspec.Meta(gt=0, le=100)] | None = None


# --- orders and tenders ---------------------------------------------------------------

class Order(Msg, frozen=True, tag="order"):
    """An order from a feeder: a set of jobs, tendered by exactly one tenderer."""

    order_id: Id
    jobs: Annotated[list[JobSpec], msgspec.Meta(max_length=MAX_JOBS)]


class CallForBids(Msg, frozen=True, tag="cfp"):
    """The tenderer's contract document for one round: the task pool it still holds.

    ``pool`` gives the jobs in full; ``pool_ids`` only names them, for a bidder that holds
    the order (every peer receives it): a job's spec does not change from round to round,
    and sending 200 of them to each bidder each round was most of a round's bytes and
    decoding (issue 10).  A bidder that cannot resolve the names answers a NoBid with
    ``needs_jobs`` and is sent the pool in full.
    """

    order_id: Id
    round: Count
    tenderer: Id
    pool: Annotated[list[JobSpec], msgspec.Meta(max_length=MAX_JOBS)] = []
    pool_ids: Annotated[list[Id], msgspec.Meta(max_length=MAX_JOBS)] = []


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
    # jobs of the pool this robot can never do: more than a full charge, the reserve kept (issue 11)
    beyond_battery: Annotated[list[Id], msgspec.Meta(max_length=MAX_JOBS)] = []


class NoBid(Msg, frozen=True, tag="nobid"):
    """An explicit no-bid, so a round can close without waiting for its deadline."""

    order_id: Id
    round: Count
    robot: Id
    current_s: NonNegative = 0.0
    reason: str = ""
    beyond_battery: Annotated[list[Id], msgspec.Meta(max_length=MAX_JOBS)] = []  # as in Bid
    # a call for bids named jobs of an order this robot does not hold: send it the pool in full
    needs_jobs: bool = False


class Award(Msg, frozen=True, tag="award"):
    order_id: Id
    round: Count
    robot: Id
    job: JobSpec
    # a transfer of the improvement step: the new holder's open list of this order as the
    # step planned it (job ids, in order); empty for an award of the auction (priced by the
    # bidder itself).  Without it the holder re-inserted the job and lost 2-3 % of the plan.
    planned: Annotated[list[Id], msgspec.Meta(max_length=MAX_JOBS)] = []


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
    """Tells all bidders which jobs left the pool (job -> winner), so they drop them from
    their bid pools: one notice per auction round, once its awards are all settled, and one
    per transfer the improvement step makes (a notice per confirmation woke every peer ten
    times a round, most of a round's deliveries; issue 10)."""

    order_id: Id
    round: Count
    awarded: Annotated[dict[Id, Id], msgspec.Meta(min_length=1, max_length=MAX_JOBS)]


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
    # robot -> its open list of this order as the improvement step planned it (job ids, in
    # order): a robot reorders what it holds of the order so, also when no job moved
    planned: Annotated[dict[Id, Annotated[list[Id], msgspec.Meta(max_length=MAX_JOBS)]],
                       msgspec.Meta(max_length=MAX_JOBS)] = {}
    # the tenderer's epoch: 0 for the first, one more than the last one known at each
    # take-over; when two robots both tender an order (a frozen tenderer that came back, a
    # partition that healed) the higher epoch wins, a tie goes to the election's ranking
    epoch: Count = 0
    # every job completed (or unassignable): the peers keep their copy of the order only
    # for the finished retention, no longer for the long one kept for take-overs
    done: bool = False


class Cancel(Msg, frozen=True, tag="cancel"):
    """The tenderer withdraws a contract (e.g. to re-tender it)."""

    order_id: Id
    job_id: Id
    robot: Id
    # after a transfer: the giver's open list of this order as the improvement step planned
    # it (job ids, in order); empty otherwise (the robot re-orders what it keeps itself)
    planned: Annotated[list[Id], msgspec.Meta(max_length=MAX_JOBS)] = []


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
    action: Literal["goto", "pick", "place", "cancel", "charge"]  # charge: at a free charger, to full
    x: Finite = 0.0
    y: Finite = 0.0
    pieces: Count = 0
    job_id: Annotated[str, msgspec.Meta(max_length=128)] = ""  # the contract served (for the twin's log)
    # pick / place: the arm's time the job gives (the catalogue's per piece); None: the body's own
    dwell_s: ServiceTime | None = None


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
    soc: Annotated[float, msgspec.Meta(ge=0, le=1)] | None = None  # the body's state of charge, if it has a battery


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
    # bad messages this robot dropped, per key expression they arrived on (issue 9): what an
    # operator's status shows; added with a default, so older peers read the rest as before
    bad_in: Annotated[dict[Annotated[str, msgspec.Meta(max_length=256)], Count], msgspec.Meta(max_length=256)] = {}
    # well-formed messages it refused as beyond their sender's authority, per key expression
    refused: Annotated[dict[Annotated[str, msgspec.Meta(max_length=256)], Count], msgspec.Meta(max_length=256)] = {}
    isolated: bool = False  # it reaches none of the peers its fleet file lists (it tenders nothing alone)
    # what was wrong with its journal at start ("" if nothing); ``recovering``: neither
    # generation was usable, so it takes no new work until the fleet has reconciled
    journal: Annotated[str, msgspec.Meta(max_length=400)] = ""
    recovering: bool = False
    queue_dropped: Count = 0  # incoming messages dropped because its bounded queue was full
    # failures of its own loop's work, per kind (a guarded step that raised: a bug, counted and
    # logged once; runtime/agent.py): what ``status`` shows beside the bad and refused counts
    faults: Annotated[dict[Annotated[str, msgspec.Meta(max_length=64)], Count], msgspec.Meta(max_length=64)] = {}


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


class _OrderHead(msgspec.Struct):
    type: str = "?"
    order_id: str = ""


_ORDER_HEAD = msgspec.msgpack.Decoder(_OrderHead)


def encode(msg: Msg) -> bytes:
    return _ENCODER.encode(msg)


# --- the nesting bound ------------------------------------------------------------------
#
# One byte of msgpack says what follows.  _FIXED[b] is the whole size of a scalar whose
# size the first byte fixes (fixint, nil, bool, fixstr, ints, floats, fixext); 0 means a
# container or a length-prefixed string / bin / ext, which the scan reads further.

def _fixed_sizes() -> tuple[int, ...]:
    fixed = [0] * 256
    for b in (*range(0x00, 0x80), *range(0xE0, 0x100), 0xC0, 0xC2, 0xC3):
        fixed[b] = 1
    for b in range(0xA0, 0xC0):
        fixed[b] = 1 + (b - 0xA0)
    for b, n in {0xCA: 5, 0xCB: 9, 0xCC: 2, 0xCD: 3, 0xCE: 5, 0xCF: 9, 0xD0: 2, 0xD1: 3, 0xD2: 5, 0xD3: 9,
                 0xD4: 3, 0xD5: 4, 0xD6: 6, 0xD7: 10, 0xD8: 18}.items():
        fixed[b] = n
    return tuple(fixed)


_FIXED = _fixed_sizes()
# (length bytes, extra bytes) of the length-prefixed strings, bins and exts
_PREFIXED = {0xD9: (1, 0), 0xDA: (2, 0), 0xDB: (4, 0), 0xC4: (1, 0), 0xC5: (2, 0), 0xC6: (4, 0),
             0xC7: (1, 1), 0xC8: (2, 1), 0xC9: (4, 1)}
# every byte that is not a container marker (fixmap, fixarray, array16/32, map16/32)
_NOT_CONTAINER = bytes(b for b in range(256) if not (0x80 <= b <= 0x9F or 0xDC <= b <= 0xDF))


def nesting_exceeds(data: bytes, limit: int = MAX_NESTING) -> bool:
    """Whether the msgpack ``data`` nests containers more than ``limit`` deep.

    Two steps, both linear and iterative (no recursion, whatever the input):

    * a C-speed bound: nesting ``d`` needs ``d`` container markers, so a payload with at
      most ``limit`` bytes that could be one is shallow enough (every small message:
      bids, confirms, awards, states of small orders, most garbage);
    * else an exact walk of the element headers, which skips strings by their length.

    Malformed or truncated input that is not too deep returns False: msgspec then
    reports what is wrong with it.
    """
    if len(data.translate(None, _NOT_CONTAINER)) <= limit:
        return False
    n, pos, depth, remaining = len(data), 0, 0, 1
    stack: list[int] = []
    fixed, prefixed = _FIXED, _PREFIXED
    while True:  # bounded: every turn consumes a byte or closes a container
        if not remaining:
            if not stack:
                return False
            remaining = stack.pop()
            depth -= 1
            continue
        if pos >= n:
            return False  # truncated: msgspec says so
        b = data[pos]
        remaining -= 1
        size = fixed[b]
        if size:
            pos += size
            continue
        if 0x80 <= b <= 0x9F:
            count = (b - 0x80) * 2 if b <= 0x8F else b - 0x90
            pos += 1
        elif 0xDC <= b <= 0xDF:
            width = 2 if b in (0xDC, 0xDE) else 4
            count = int.from_bytes(data[pos + 1:pos + 1 + width], "big") * (2 if b >= 0xDE else 1)
            pos += 1 + width
        elif b in prefixed:
            width, extra = prefixed[b]
            pos += 1 + width + extra + int.from_bytes(data[pos + 1:pos + 1 + width], "big")
            continue
        else:
            return False  # 0xc1, never used: msgspec refuses it
        if count:
            if count > n - pos:
                return False  # more elements than bytes left: cannot be complete, msgspec refuses it
            stack.append(remaining)
            remaining = count
            depth += 1
            if depth > limit:
                return True


# The nesting walk runs on payloads up to this size.  Measured (tests/benchmarks/
# bench_decode.py): the walk costs about what msgspec's decode costs per element, so on
# a large valid message it would halve throughput (a CallForBids of 200 jobs: 0.53x);
# up to 4 KiB it costs microseconds.  Above, msgspec's own recursion limit still stops a
# deep payload (its RecursionError becomes a WireError): the bound there is ~1000 levels
# and depends on the caller's stack, which is harmless, only less exact.
SCAN_MAX_BYTES = 4096
_MAP_STARTS = frozenset((*range(0x80, 0x90), 0xDE, 0xDF))  # fixmap, map16, map32


def _bounds_error(data: bytes) -> str | None:
    """Why ``data`` is refused before decoding (type, size, nesting), or None.

    Every message is a map (a Struct), and msgspec refuses any other value at its first
    byte, so only a payload that starts with a map needs the nesting walk.
    """
    if not isinstance(data, (bytes, bytearray, memoryview)):
        return f"not bytes but {type(data).__name__}"
    n = len(data)
    if n > MAX_MESSAGE_BYTES:
        return f"message of {n} bytes (at most {MAX_MESSAGE_BYTES})"
    if MAX_NESTING < n <= SCAN_MAX_BYTES and data[0] in _MAP_STARTS and nesting_exceeds(bytes(data)):
        return f"nested more than {MAX_NESTING} levels deep"
    return None


def decode(data: bytes) -> Msg:
    """Decode and validate one message; :class:`WireError` says what is wrong.

    It raises nothing else, whatever ``data`` is: the bounds are checked first, and
    any exception msgspec or a validator raises (RecursionError, MemoryError,
    OverflowError, UnicodeDecodeError, ...) becomes a :class:`WireError`, because one
    escaping exception would end the loop of every agent the message reaches.
    """
    why = _bounds_error(data)
    if why is not None:
        raise WireError(f"undecodable message: {why}")
    try:
        msg = _DECODER.decode(data)
    except msgspec.DecodeError as exc:
        try:
            head = _HEADER.decode(data)
        except Exception:
            raise WireError(f"undecodable message: {_clip(exc)}") from None
        if head.v != PROTOCOL_VERSION:
            raise WireError(f"protocol version {_clip(head.v)} from {_clip(head.sender)!r}; this agent speaks "
                            f"{PROTOCOL_VERSION}") from None
        raise WireError(f"invalid {_clip(head.type)!r} message from {_clip(head.sender)!r}: {_clip(exc)}") from None
    except RecursionError:  # a payload above SCAN_MAX_BYTES nested past msgspec's own limit
        raise WireError("undecodable message: nested too deep to decode") from None
    except Exception as exc:  # the last line of defence: never anything but WireError
        raise WireError(f"undecodable message: {type(exc).__name__}: {_clip(exc)}") from None
    if msg.v != PROTOCOL_VERSION:
        raise WireError(f"protocol version {msg.v} from {msg.sender!r}; this agent speaks {PROTOCOL_VERSION}")
    return msg  # NaN and infinities already fail the range constraints


def _clip(value: object, n: int = 200) -> str:
    """At most ``n`` characters of ``str(value)``: an error line stays one short line."""
    try:
        text = str(value)
    except Exception:
        return "?"
    return " ".join(text[:n].split())


def peek_order(data: bytes) -> tuple[str, str]:
    """Best-effort (type, order_id) of a raw message, without decoding the rest; never raises.

    msgspec skips the other fields (a call for bids' pool) without building them, so a
    receiver can refuse an unwanted call for bids for a fraction of a full decode.
    """
    try:
        if _bounds_error(data) is not None:
            return "?", ""
        head = _ORDER_HEAD.decode(data)
        return _clip(head.type, 32), _clip(head.order_id, 128)
    except Exception:
        return "?", ""


def kind_of(data: bytes) -> tuple[str, str]:
    """Best-effort (type, sender) of a raw message, for logs; it never raises.

    Both values are what the payload claims, so they are only ever shown, never used as
    a key of anything that grows (a forger names any sender it likes).
    """
    try:
        if _bounds_error(data) is not None:
            return "?", "?"
        head = _HEADER.decode(data)
        return _clip(head.type, 32), _clip(head.sender, 64)
    except Exception:
        return "?", "?"
