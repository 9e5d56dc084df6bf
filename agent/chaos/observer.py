"""The invariant, checked from outside: what every live robot's contracts queryable answers.

For every job of every accepted order, once faults have stopped and the fleet has had
time to converge: **exactly one live robot holds it, or it is completed exactly once, or
it is unassignable**: no robot of the fleet file is capable of it, or no *live* one is
(the only robots that could do it are dead; counted in :attr:`Verdict.stranded`, not a
violation).  The observer uses
none of the agents' own logic (no election, no tender state, no order states): only the
fleet file (robots and their capabilities), the orders it submitted, the liveliness
tokens and the contract lists the robots answer with.  Each *answer* counts, not each
robot id, so two processes answering for one id are seen as two holders.

:func:`check` is pure (synthetic contract sets in, a :class:`Verdict` out); :class:`Observer`
feeds it from a live fleet through the feeder's public :class:`FleetClient`.

Violations by kind:

=============  ==========================================================================
``lost``       an expected job no live robot holds (neither open nor done)
``duplicated`` an open job held by two or more answers (robots, or processes of one id)
``done-twice`` a job completed by two or more answers
``done+held``  a job completed by one answer and still held open by another
``incapable``  a job held (open) by a robot the fleet file says is not capable of it
``stray``      a job held for an accepted order that the order does not have
``identity``   two or more processes answer for one robot id
=============  ==========================================================================
The campaign adds ``crashed`` (an agent exited without being killed), ``stalled`` (a
phase the scenario waits for never came) and ``unstable`` (the invariant held at times
but never for the whole stability window).
"""

from __future__ import annotations

import time
from collections import Counter
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field

from tendernet.protocol import keys
from tendernet.protocol.fleet import FleetConfig
from tendernet.protocol.messages import Contracts, JobSpec, WireError, decode

__all__ = ["KINDS", "Observer", "Snapshot", "Verdict", "capable", "check", "unassignable"]

KINDS = ("lost", "duplicated", "done-twice", "done+held", "incapable", "stray", "identity")
MAX_EXAMPLES = 12
QUERY_TIMEOUT_S = 1.0  # a frozen robot's queryable is waited for this long


def capable(capabilities: Mapping[str, float], requires: Mapping[str, float]) -> bool:
    """Formula (4), restated here so the observer shares no code with the agents: every
    required quantity is met (a missing capability is 0)."""
    return all(capabilities.get(k, 0.0) >= q for k, q in requires.items())


def unassignable(config: FleetConfig, jobs: Sequence[JobSpec]) -> set[str]:
    """The jobs no robot of the fleet file is capable of."""
    return {j.job_id for j in jobs if not any(capable(r.capabilities, j.requires) for r in config.robots)}


@dataclass(frozen=True)
class Snapshot:
    """What the fleet said at one moment: the live robot ids and every answer from a live robot."""

    t: float
    live: frozenset[str]
    answers: tuple[Contracts, ...]


@dataclass
class Verdict:
    """The invariant at one snapshot: violations by kind, a few examples, and the held count."""

    violations: Counter[str] = field(default_factory=Counter)
    examples: list[str] = field(default_factory=list)
    expected: int = 0  # jobs that must be held (accepted orders, less the unassignable)
    held_once: int = 0  # of those, held (open or done) by exactly one answer
    stranded: int = 0  # jobs only dead robots were capable of: unassignable now, not expected

    @property
    def ok(self) -> bool:
        return not self.violations

    @property
    def good(self) -> bool:
        """The invariant holds, and not vacuously (some job is expected: the fleet is not all down)."""
        return self.ok and self.expected > 0

    def note(self, kind: str, text: str, n: int = 1) -> None:
        self.violations[kind] += n
        if len(self.examples) < MAX_EXAMPLES:
            self.examples.append(f"{kind}: {text}")

    def summary(self) -> str:
        stranded = f" ({self.stranded} only dead robots could do)" if self.stranded else ""
        if self.ok:
            return f"ok: {self.held_once}/{self.expected} jobs held once{stranded}"
        kinds = ", ".join(f"{k}={n}" for k, n in sorted(self.violations.items()))
        return f"{kinds}; {self.held_once}/{self.expected} jobs held once{stranded}"


def check(orders: Mapping[str, Sequence[JobSpec]], answers: Sequence[Contracts], live: Collection[str],
          config: FleetConfig, unassignable_jobs: Mapping[str, Collection[str]] | None = None) -> Verdict:
    """The invariant over ``orders`` (order -> its jobs) given the ``answers`` of the live robots.

    ``unassignable_jobs``: order -> jobs nobody is capable of (default: computed from the
    fleet file).  Answers from robots not in ``live`` are ignored (a dead robot holds nothing);
    a job no live robot is capable of is not expected either (:attr:`Verdict.stranded`).
    """
    v = Verdict()
    caps = {r.id: r.capabilities for r in config.robots}
    live_caps = [c for r, c in caps.items() if r in live]
    answers = [a for a in answers if a.robot in live]
    per_robot = Counter(a.robot for a in answers)
    for robot, n in sorted(per_robot.items()):
        if n > 1:
            v.note("identity", f"{n} processes answer for robot {robot}")
    open_by: dict[tuple[str, str], list[str]] = {}
    done_by: dict[tuple[str, str], list[str]] = {}
    for a in answers:
        for h in a.contracts:
            if h.order_id not in orders:
                continue  # not an order this observer submitted: none of its business
            table = done_by if h.done else open_by
            table.setdefault((h.order_id, h.job.job_id), []).append(a.robot)
    for order_id, jobs in orders.items():
        known = {j.job_id: j for j in jobs}
        nobody = set(unassignable_jobs[order_id]) if unassignable_jobs is not None and order_id in unassignable_jobs \
            else unassignable(config, jobs)
        for (oid, job_id), robots in sorted({**open_by, **done_by}.items()):
            if oid == order_id and job_id not in known:
                v.note("stray", f"{oid}/{job_id} held by {'+'.join(robots)}, not a job of the order")
        for job_id, job in known.items():
            key = (order_id, job_id)
            holding, done = open_by.get(key, []), done_by.get(key, [])
            for robot in holding:
                if robot in caps and not capable(caps[robot], job.requires):
                    v.note("incapable", f"{order_id}/{job_id} held by {robot}, which lacks {dict(job.requires)}")
            if job_id in nobody:
                continue
            if not holding and not done and not any(capable(c, job.requires) for c in live_caps):
                v.stranded += 1
                continue
            v.expected += 1
            if len(done) > 1:
                v.note("done-twice", f"{order_id}/{job_id} completed by {'+'.join(done)}")
            elif done and holding:
                v.note("done+held", f"{order_id}/{job_id} completed by {done[0]}, held by {'+'.join(holding)}")
            elif len(holding) > 1:
                v.note("duplicated", f"{order_id}/{job_id} held by {'+'.join(holding)}")
            elif not holding and not done:
                v.note("lost", f"{order_id}/{job_id} held by nobody")
            else:
                v.held_once += 1
    return v


class Observer:
    """Reads a live fleet through a :class:`~tendernet.agent.runtime.feeder.FleetClient` (open)."""

    def __init__(self, client, config: FleetConfig, orders: Mapping[str, Sequence[JobSpec]],
                 timeout_s: float = QUERY_TIMEOUT_S) -> None:
        self.client = client
        self.config = config
        self.orders = dict(orders)
        self.timeout_s = timeout_s
        self._nobody = {oid: unassignable(config, jobs) for oid, jobs in self.orders.items()}

    def snapshot(self) -> Snapshot:
        """Live ids (tokens), then every answer to one contracts query (each process's, not one per id)."""
        live = frozenset(self.client.live())
        answers = []
        for reply in self.client.bus.query(keys.contracts_all(self.config.name), timeout_s=self.timeout_s):
            raw = reply[1] if isinstance(reply, tuple) else reply  # (key, payload) since the sender-keyed scheme
            try:
                msg = decode(raw)
            except WireError:
                continue
            if isinstance(msg, Contracts):
                answers.append(msg)
        return Snapshot(time.monotonic(), live, tuple(answers))

    def verdict(self, snap: Snapshot | None = None) -> Verdict:
        snap = snap or self.snapshot()
        return check(self.orders, snap.answers, snap.live, self.config, self._nobody)
