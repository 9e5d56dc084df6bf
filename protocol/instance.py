"""The planning instance and plan formats (``formats/instance.md``): the stable JSON contract.

Decoding validates twice: msgspec checks types and ranges while it parses, then
:func:`check_instance` / :func:`check_plan` check what a schema cannot (unique ids, a
route naming an unknown robot, finite coordinates).  Every failure is an
:class:`InstanceError` whose message names the JSON path of the fault, e.g.
``at `$.robots[1].speed```, so the CLI can print it on one line.

Ids (instance name, robot and task ids, kinds, capability names) are the wire's
:data:`~tendernet.protocol.types.Id`: an instance the agents could not negotiate fails
here, at load time, naming the path (``at `$.tasks[3].id```).

Limits (docs/instance-format.md, "Limits"): at most :data:`MAX_ROBOTS` robots and
:data:`MAX_TASKS` tasks (what one order can carry on the wire), coordinates, speeds,
service times, capability values and counts from :mod:`~tendernet.protocol.types`,
waves up to :data:`MAX_WAVE`.  They are msgspec constraints, so a file beyond one fails
while it is parsed (a list too long before anything is computed from it), naming the
JSON path; before them, ``wave = 2**63`` overflowed numpy and 10^6 tasks asked for a
14.6 TiB distance matrix.

Evolution rules: new fields get defaults; fields are never reordered or re-typed.
Unknown fields are ignored (the format says fields may be added), so an older reader
accepts a newer file.
"""

from __future__ import annotations

import json
import math
from typing import Annotated, Literal

import msgspec

from tendernet.protocol.errors import TendernetError
from tendernet.protocol.messages import MAX_JOBS
from tendernet.protocol.types import (
    MAX_PIECES,
    Coord,
    Id,
    NonNegative,
    Objective,
    Point,
    Positive,
    Quantities,
    ServiceTime,
    Speed,
    Stops,
    explain,
)

MAX_ROBOTS = 1000  # a fleet's robots see each other's liveliness: the wire's `sees` list holds 1024
MAX_TASKS = MAX_JOBS  # every task of an instance can travel in one order
MAX_WAVE = 10**6  # wave numbers (sparse is fine: the planner loops over the waves present)
MAX_TEXT = 4096  # `source`, `layout`


class InstanceError(TendernetError, ValueError):
    """A malformed or inconsistent instance or plan; the message names the JSON path."""


class Credit(msgspec.Struct, frozen=True, kw_only=True):
    """The ``credit`` section of an instance and of a fleet file: formulas (6) and (7).

    Section 4.1 / Table 2 defaults.  The planner's own parameter object is
    ``tendernet.agent.planning.credit.CreditParams``; the adapters convert.  Unknown
    keys are ignored here as everywhere in the instance format (fields may be added).
    """

    alpha: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.3  # credit weight in bid (6)
    beta: Positive = 10.0  # credit upper limit
    xi: NonNegative = 2.0  # reward per completed task (7)
    initial: NonNegative = 5.0  # initial credit per robot and task kind


class Robot(msgspec.Struct, frozen=True, kw_only=True):
    """A robot of the instance: the same bounds as a fleet file's robot and its announcement on the wire."""

    id: Id
    start: Point
    speed: Speed = 1.0
    capabilities: Quantities = {}
    # carrying goods (inside a job with stops, from its first pick to its place); None: 2/3 of
    # speed (Table 7), as the fleet file and the twin take it
    speed_loaded: Speed | None = None


class Task(msgspec.Struct, frozen=True, kw_only=True):
    """A task: the same bounds as a job on the wire (``messages.JobSpec``), so every task can be ordered."""

    id: Id
    at: Point
    kind: Id = "move"
    requires: Quantities = {}
    wave: Annotated[int, msgspec.Meta(ge=0, le=MAX_WAVE)] = 0
    service_s: ServiceTime = 0.0  # dwell at `at`
    pieces: Annotated[int, msgspec.Meta(ge=0, le=MAX_PIECES)] = 1  # the arm's items at `at` (as JobSpec.pieces)
    stops: Stops = []  # further points the job visits after `at`; it ends at the last one (types.Stop)


class Instance(msgspec.Struct, frozen=True, kw_only=True):
    name: Id
    robots: Annotated[list[Robot], msgspec.Meta(max_length=MAX_ROBOTS)]
    tasks: Annotated[list[Task], msgspec.Meta(max_length=MAX_TASKS)]
    metric: Literal["euclidean", "manhattan"] = "euclidean"
    waves_after: Literal["allocated", "completed"] = "allocated"
    credit: Credit = Credit()
    source: Annotated[str, msgspec.Meta(max_length=MAX_TEXT)] = ""
    # a sim2d layout (name or file): travel costs are then paths around its obstacles
    layout: Annotated[str, msgspec.Meta(max_length=MAX_TEXT)] = ""
    # what plans of this instance minimise unless told otherwise (`--objective`):
    # the latest completion time (ties: total distance) or the total distance alone
    objective: Objective = "makespan"


class Plan(msgspec.Struct, kw_only=True):
    instance: str
    method: str
    seed: int
    routes: dict[str, list[str]]
    unassigned: list[str]
    total_distance: float
    makespan: float
    per_robot_distance: dict[str, float]
    wall_s: float = 0.0
    makespan_s: float = 0.0  # longest completion time: distance / speed + service
    per_robot_time_s: dict[str, float] = {}
    objective: str = ""  # what the plan minimised: "makespan" or "distance" ("" = not said)
    distance_variance: float = 0.0  # population variance of per_robot_distance (the paper's measure)


def _check_coord(xy: Coord, path: str) -> None:
    for k, v in enumerate(xy):
        if not math.isfinite(v):
            raise InstanceError(f"coordinate is not finite ({v}) - at `{path}[{k}]`")


def _check_unique(ids: list[str], path: str) -> None:
    seen: set[str] = set()
    for k, ident in enumerate(ids):
        if ident in seen:
            raise InstanceError(f"duplicate id {ident!r} - at `{path}[{k}].id`")
        seen.add(ident)


def check_instance(inst: Instance) -> Instance:
    """Semantic checks a schema cannot express; returns ``inst`` unchanged when it passes."""
    if not inst.robots:
        raise InstanceError("an instance needs at least one robot - at `$.robots`")
    _check_unique([r.id for r in inst.robots], "$.robots")
    _check_unique([t.id for t in inst.tasks], "$.tasks")
    for k, r in enumerate(inst.robots):
        _check_coord(r.start, f"$.robots[{k}].start")
        for name, v in r.capabilities.items():
            if not math.isfinite(v):
                raise InstanceError(f"capability is not finite - at `$.robots[{k}].capabilities.{name}`")
    for k, t in enumerate(inst.tasks):
        _check_coord(t.at, f"$.tasks[{k}].at")
        for name, v in t.requires.items():
            if not math.isfinite(v):
                raise InstanceError(f"requirement is not finite - at `$.tasks[{k}].requires.{name}`")
        if not math.isfinite(t.service_s):
            raise InstanceError(f"service time is not finite - at `$.tasks[{k}].service_s`")
    return inst


def _non_finite_path(data: bytes) -> str | None:
    """Where a NaN / Infinity literal sits (Python's json writes them; JSON forbids them)."""
    try:
        doc = json.loads(data)
    except (ValueError, UnicodeDecodeError, RecursionError):
        return None

    def walk(node: object, path: str) -> str | None:
        if isinstance(node, float) and not math.isfinite(node):
            return path
        items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
        for key, child in items:
            found = walk(child, f"{path}.{key}" if isinstance(key, str) else f"{path}[{key}]")
            if found:
                return found
        return None

    try:
        return walk(doc, "$")
    except RecursionError:  # nested deeper than the walk goes: just not located
        return None


def _decode(data: bytes, kind: type):
    """Parse one file; every failure is one :class:`InstanceError` line, never a traceback."""
    try:
        return msgspec.json.decode(data, type=kind)
    except msgspec.ValidationError as exc:
        raise InstanceError(explain(str(exc))) from None
    except msgspec.DecodeError as exc:
        where = _non_finite_path(data)
        if where:
            raise InstanceError(f"number is not finite (NaN or Infinity) - at `{where}`") from None
        raise InstanceError(str(exc)) from None
    except RecursionError:  # msgspec skips an unknown field recursively (issue 9)
        raise InstanceError("nested too deeply to be an instance or plan file") from None
    except Exception as exc:  # MemoryError, OverflowError, ...: still one line
        raise InstanceError(f"cannot be read ({type(exc).__name__})") from None


def decode_instance(data: bytes) -> Instance:
    """Parse and validate an instance; raises :class:`InstanceError` naming the JSON path."""
    return check_instance(_decode(data, Instance))


def check_plan(plan: Plan, inst: Instance) -> Plan:
    """Check that a plan fits its instance: known robots and tasks, each task exactly once."""
    robot_ids = {r.id for r in inst.robots}
    task_ids = {t.id for t in inst.tasks}
    seen: dict[str, str] = {}

    def claim(tid: str, where: str) -> None:
        if tid not in task_ids:
            raise InstanceError(f"unknown task {tid!r} - at `{where}`")
        if tid in seen:
            raise InstanceError(f"task {tid!r} appears twice ({seen[tid]}) - at `{where}`")
        seen[tid] = where

    for rid, route in plan.routes.items():
        if rid not in robot_ids:
            raise InstanceError(f"route for unknown robot {rid!r} - at `$.routes.{rid}`")
        for k, tid in enumerate(route):
            claim(tid, f"$.routes.{rid}[{k}]")
    for k, tid in enumerate(plan.unassigned):
        claim(tid, f"$.unassigned[{k}]")
    missing = sorted(task_ids - seen.keys())
    if missing:
        raise InstanceError(f"tasks missing from the plan: {', '.join(missing[:5])} - at `$.routes`")
    return plan


def decode_plan(data: bytes, inst: Instance) -> Plan:
    return check_plan(_decode(data, Plan), inst)


def encode(obj: Instance | Plan) -> bytes:
    return msgspec.json.format(msgspec.json.encode(obj), indent=1)
