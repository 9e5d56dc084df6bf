"""The tenderer of one order: task pool, rounds of bids, award, confirmation, supervision.

One round (section 3.2.3): a call for bids with the remaining task pool goes to every
live robot capable of at least one pooled task (pre-selection (4)); the round closes as
soon as every one of them has answered (a bid or an explicit no-bid) or at the bid
deadline; bids are scored with (16)-(17); the winner gets the award and must confirm
before the confirm deadline (the award is re-sent a bounded number of times, a
repeated award is idempotent at the bidder); only then does the job leave the pool and
every bidder hear of it.  A decline or a silent winner puts the job back; a robot that
declined or ignored a job twice is not awarded it again in this order.

With ``TimingSettings.awards_per_round`` > 1 a round awards several bids at once (distinct jobs,
distinct robots, in score order with the fleet makespan of (16) updated after each:
:func:`~tendernet.agent.planning.auction.select_awards`); each award has its own confirm
deadline, retries and strikes, and the next round opens when all of them are settled.

When a contractor's liveliness token vanishes its unfinished jobs of this order go back
to the pool.  Results update the credit (7) of the contractor for the job's kind.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Literal, TypeVar

import numpy as np

from tendernet.agent.planning.auction import AuctionParams, select_awards
from tendernet.agent.planning.capability import capable_one
from tendernet.agent.planning.credit import CreditParams, update_credit
from tendernet.agent.roles.send import Send
from tendernet.protocol.fleet import TimingSettings
from tendernet.protocol.messages import (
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
    JobSpec,
    NoBid,
    Order,
    OrderState,
    Progress,
    Result,
)

log = logging.getLogger(__name__)

Phase = Literal["idle", "collecting", "awarding", "done"]
# After an order's last change its state is repeated this much longer: enough for a
# restarted or partitioned bidder (lease 2 s) to hear the truth and drop stale contracts.
STATE_QUIET_S = 10.0


@dataclass
class Pending:
    """An award of the auction out to ``robot``, not confirmed yet: re-sent at ``deadline``."""

    robot: str
    tries: int
    deadline: float


P = TypeVar("P", bound=Pending)  # an award out: of the auction, or of a transfer


@dataclass
class Move(Pending):
    """A transfer in flight: its award to ``robot`` is out; ``old`` holds the job until ``robot`` confirms."""

    old: str = ""


@dataclass
class OrderTender:
    order: Order
    me: str
    next_id: Callable[[], str]
    timing: TimingSettings = field(default_factory=TimingSettings)  # the fleet's one timing table
    auction: AuctionParams = field(default_factory=AuctionParams)
    credit_params: CreditParams = field(default_factory=CreditParams)  # (7): xi, beta, the initial credit
    # what the fleet minimises (its fleet file's `objective`): under "makespan" the bidders'
    # bids (14) are completion times in seconds, scaled here to distance units as (16) is,
    # and the improvement step minimises the latest completion time (roles/improve.py)
    objective: str = "distance"
    pool: dict[str, JobSpec] = field(default_factory=dict)
    assigned: dict[str, str] = field(default_factory=dict)  # job -> robot (confirmed)
    completed: set[str] = field(default_factory=set)
    # job -> robots that held it before (a transfer's giver, a holder presumed lost): they
    # may still report it done; anyone else's result for it is not believed (issue 9)
    former: dict[str, set[str]] = field(default_factory=dict)
    started: set[str] = field(default_factory=set)  # execution began: no longer transferable
    unassignable: list[str] = field(default_factory=list)
    # job -> robots that said it needs more than their full charge (Bid/NoBid.beyond_battery)
    beyond: dict[str, set[str]] = field(default_factory=dict)
    round: int = 0
    phase: Phase = "idle"  # idle -> collecting -> awarding -> idle ... ; "done" when the pool is empty
    expected: set[str] = field(default_factory=set)
    answers: dict[str, Bid | NoBid] = field(default_factory=dict)
    deadline: float = 0.0
    pending: dict[str, Pending] = field(default_factory=dict)  # job -> its award awaiting confirmation
    strikes: dict[tuple[str, str], int] = field(default_factory=dict)
    credit: dict[tuple[str, str], float] = field(default_factory=dict)  # (robot, kind) -> CrV
    awards: int = 0
    messages_out: int = 0
    cfp: CallForBids | None = None
    resend_at: float = 0.0
    transfers: list[tuple[str, str, str]] = field(default_factory=list)  # (job, from, to) still to do
    moving: dict[str, Move] = field(default_factory=dict)  # job -> its transfer in flight
    planned: dict[str, list[str]] = field(default_factory=dict)  # robot -> its open list as the step planned it
    improved: bool = False  # the improvement step ran (once per order)
    opened_at: float = 0.0
    changed_at: float = 0.0  # last time the assignment changed (drives state repeats)
    latencies: list[float] = field(default_factory=list)  # round opened -> award confirmed, s
    # the round's confirmed awards (job -> robot), told to every bidder in one Awarded notice
    # once the round's awarding is over (tick)
    round_awarded: dict[str, str] = field(default_factory=dict)
    first_open: float | None = None  # when the first round opened (the benchmarks' time zero)
    confirmed_at: dict[str, float] = field(default_factory=dict)  # job -> its last confirmation (award or transfer)
    # the audit (reconcile): findings of the last audit, acted on when the next one repeats them
    suspects: set[tuple[str, str, str, str]] = field(default_factory=set)
    repairs: int = 0  # discrepancies the audits repaired (orphans re-tendered, duplicates cancelled ...)
    epoch: int = 0  # see OrderState.epoch: fencing between two tenderers of one order

    def __post_init__(self) -> None:
        self.jobs: dict[str, JobSpec] = {j.job_id: j for j in self.order.jobs}
        if not self.pool and not self.assigned:
            self.pool = dict(self.jobs)

    def allocated(self) -> bool:
        return not self.pool and not self.pending and not self.moving

    def finished(self) -> bool:
        """Settled and every assigned job completed: nothing of this order is left to do."""
        return self.settled() and set(self.assigned) <= self.completed

    def settled(self) -> bool:
        """Allocated and done improving: the plan will not change unless a robot is lost."""
        return self.allocated() and not self.transfers and self.improved

    def wants_improvement(self) -> bool:
        return self.allocated() and not self.improved and bool(self.assigned)

    def start_transfers(self, transfers: list[tuple[str, str, str]], now: float,
                        planned: dict[str, list[str]] | None = None) -> None:
        """The improvement step's moves (see :mod:`tendernet.agent.roles.improve`), a few at a time.

        ``planned``: each robot's open list of this order as the step planned it (job ids in
        order); a transfer's award tells it to the new holder and its cancel to the old one,
        so the fleet ends with the lists that were searched, not re-insertions of them.
        """
        self.improved = True
        self.transfers = [t for t in transfers if self.assigned.get(t[0]) == t[1] and t[0] not in self.started]
        self.planned = dict(planned or {})
        self.deadline = min(self.deadline, now)
        self.changed_at = now

    # --- the audit: the order's state checked against what the robots hold ----------------

    def open_jobs(self) -> bool:
        """Whether anything of this order is still to be allocated or executed (audits run)."""
        return bool(self.pool) or any(j not in self.completed for j in self.assigned)

    def reconcile(self, lists: dict[str, Contracts], now: float) -> list[Send]:
        """Compare who this tenderer believes holds each job with what the robots say they hold.

        ``lists``: the contracts answers of the live robots (this one's own included).  The
        invariant (issue 8): every job held by exactly one live robot, or completed, or
        unassignable.  Each discrepancy is a finding; one is acted on only when two audits in
        a row find it (an answer is a snapshot, and a confirmation or cancel may be on its way),
        and never on a job with an award or transfer in flight:

        * ``orphan``: its holder answered without it (a lost journal, a cancel that crossed a
          re-award, a frozen peer that came back): back to the pool, tendered again;
        * ``adopt``: the believed holder lacks it but another robot holds it (a take-over
          that missed an answer, a partition that healed): that robot is the holder;
        * ``duplicate``: held by more robots than the holder (a peer presumed dead that came
          back, two tenderers during a partition): the others are sent a cancel;
        * ``done``: a robot reports it done (its Result was lost): completed.
        """
        order_id = self.order.order_id
        held: dict[str, list[str]] = {}
        done_by: dict[str, str] = {}
        for robot, answer in sorted(lists.items()):
            for h in answer.contracts:
                if h.order_id != order_id or h.job.job_id not in self.jobs:
                    continue
                if h.done:
                    done_by.setdefault(h.job.job_id, robot)
                else:
                    held.setdefault(h.job.job_id, []).append(robot)
        busy = set(self.pending) | set(self.moving)
        findings: set[tuple[str, str, str, str]] = set()
        for job_id in self.jobs:
            if job_id in busy or job_id in self.unassignable:
                continue
            owner = self.assigned.get(job_id, "")
            holders = held.get(job_id, [])
            if job_id in self.completed:
                findings |= {("duplicate", job_id, r, owner) for r in holders}
                continue
            if job_id in done_by:
                findings.add(("done", job_id, done_by[job_id], owner))
                continue
            if owner and owner not in lists:
                continue  # no answer from the holder: its liveliness decides, not this audit
            if owner in holders:
                findings |= {("duplicate", job_id, r, owner) for r in holders if r != owner}
            elif holders:
                findings.add(("adopt", job_id, holders[0], owner))
                findings |= {("duplicate", job_id, r, owner) for r in holders[1:]}
            elif owner:
                findings.add(("orphan", job_id, owner, owner))
        confirmed, self.suspects = findings & self.suspects, findings
        out: list[Send] = []
        for kind, job_id, robot, owner in sorted(confirmed):
            if self.assigned.get(job_id, "") != owner:
                continue  # changed meanwhile (an earlier finding of this audit moved it)
            if kind == "orphan":
                del self.assigned[job_id]
                self.pool[job_id] = self.jobs[job_id]
                self.started.discard(job_id)
                if self.phase == "done":
                    self.phase = "idle"
            elif kind == "adopt":
                self.assigned[job_id] = robot
                self.pool.pop(job_id, None)
            elif kind == "done":
                self.assigned[job_id] = robot
                self.pool.pop(job_id, None)
                self.completed.add(job_id)
            else:
                out.append(Send("inbox", robot, Cancel(sender=self.me, msg_id=self.next_id(), order_id=order_id,
                                                       job_id=job_id, robot=robot)))
            self.repairs += 1
            self.changed_at = now
        if confirmed:
            self.suspects -= confirmed
        self.messages_out += len(out)
        return out

    # --- the round machine --------------------------------------------------------------

    def tick(self, now: float, live: dict[str, Capabilities],
             known: dict[str, Capabilities] | None = None) -> list[Send]:
        """Advance the round machine; ``live``: robots with a token, ``known``: the whole table."""
        out: list[Send] = []
        if self.phase == "collecting":
            self.expected &= set(live)  # a bidder that left will not answer
            if self.expected <= set(self.answers) or now >= self.deadline:
                out += self._close_round(now, live)
            elif now >= self.resend_at and self.cfp is not None:
                # the silent ones may have lost the call (or their answer): ask again;
                # a bidder answers a repeated call from its bid pool, unchanged
                silent = sorted(self.expected - set(self.answers))
                out += [Send("inbox", r, self.cfp) for r in silent]
                self.resend_at = now + self.timing.bid_deadline_s / 3
        elif self.phase == "awarding":
            out += self._expire(self.pending, now, live)
            self._awarding_over(now)
        if self.round_awarded and self.phase != "awarding":
            out.append(Send("news", self.order.order_id, Awarded(
                sender=self.me, msg_id=self.next_id(), order_id=self.order.order_id, round=self.round,
                awarded=self.round_awarded)))
            self.round_awarded = {}
        if self.moving:
            out += self._expire(self.moving, now, live)
        if self.phase in ("idle", "done") and not self.pool and not self.pending and self.transfers:
            out += self._next_transfers(now, live)
        if self.phase == "idle" and now >= self.deadline:
            out += self._open_round(now, live, live if known is None else known)
        self.messages_out += len(out)
        return out

    def _open_round(self, now: float, live: dict[str, Capabilities],
                    known: dict[str, Capabilities]) -> list[Send]:
        if not self.pool:
            self.phase = "done"
            return []
        # a job no robot of the capability table can do is dropped and reported (step 2)
        for jid, job in list(self.pool.items()):
            if known and not any(capable_one(c.capabilities, job.requires) for c in known.values()):
                self.unassignable.append(jid)
                del self.pool[jid]
        if not self.pool:
            self.phase = "done"
            return []
        eligible = {r for r, c in live.items()
                    if any(capable_one(c.capabilities, j.requires) for j in self.pool.values())}
        if not eligible:  # all capable robots gone: wait and retry
            self.deadline = now + self.timing.retry_idle_s
            return []
        self.round += 1
        if self.first_open is None:
            self.first_open = now
        self.phase, self.expected, self.answers = "collecting", eligible, {}
        self.deadline = now + self.timing.bid_deadline_s
        cfp = CallForBids(sender=self.me, msg_id=self.next_id(), order_id=self.order.order_id, round=self.round,
                          tenderer=self.me, pool=list(self.pool.values()))
        self.cfp, self.resend_at, self.opened_at = cfp, now + self.timing.bid_deadline_s / 3, now
        return [Send("inbox", r, cfp) for r in sorted(eligible)]

    def _drop_beyond_battery(self, live: dict[str, Capabilities]) -> None:
        """A job every live robot capable of it said needs more than its full charge is dropped
        and reported, as one no robot is capable of (step 2): retried, it would be declined for
        ever.  Robots' batteries do not grow, so what each said is kept for the order."""
        for a in self.answers.values():
            for jid in a.beyond_battery:
                if jid in self.pool:
                    self.beyond.setdefault(jid, set()).add(a.robot)
        for jid, robots in list(self.beyond.items()):
            job = self.pool.get(jid)
            if job is None:
                continue
            capable = {r for r, c in live.items() if capable_one(c.capabilities, job.requires)}
            if capable and capable <= robots:
                self.unassignable.append(jid)
                del self.pool[jid]
                log.warning("order %s: job %s is unassignable: it needs more than a full charge of every "
                            "robot capable of it (%s)", self.order.order_id, jid, ", ".join(sorted(capable)))

    def _close_round(self, now: float, live: dict[str, Capabilities]) -> list[Send]:
        self._drop_beyond_battery(live)
        bids = [a for r, a in sorted(self.answers.items()) if isinstance(a, Bid) and r in live
                and a.job_id in self.pool and self.strikes.get((a.job_id, r), 0) < self.timing.strikes]
        self.phase, self.deadline = "idle", now
        if not bids:
            self.deadline = now + self.timing.retry_idle_s
            return []
        speeds = np.array([c.speed for c in live.values()])
        ref = float(speeds.mean())  # completion times in distance-equivalent units, as in-process
        fleet_makespan = max([a.current_s for a in self.answers.values()] + [0.0]) * ref
        prices = np.array([b.bid for b in bids]) * (ref if self.objective == "makespan" else 1.0)
        picks = select_awards([b.job_id for b in bids], prices, np.array([b.completion_s * ref for b in bids]),
                              fleet_makespan, self.auction, limit=self.timing.awards_per_round)
        self.phase = "awarding"
        out: list[Send] = []
        for w in picks:
            self.pending[bids[w].job_id] = Pending(bids[w].robot, 0, now)
            out += self._send_award(bids[w].job_id, now, self.pending)
        return out

    def _next_transfers(self, now: float, live: dict[str, Capabilities]) -> list[Send]:
        """Start transfers, in their order, up to ``parallel_transfers`` in flight, no robot in two."""
        out: list[Send] = []
        busy = {r for m in self.moving.values() for r in (m.robot, m.old)}
        keep: list[tuple[str, str, str]] = []
        for job_id, old, new in self.transfers:
            if not (self.assigned.get(job_id) == old and new in live and old in live and job_id not in self.started
                    and job_id not in self.moving):
                continue  # moved, lost or started meanwhile: dropped
            if len(self.moving) >= self.timing.parallel_transfers or old in busy or new in busy:
                keep.append((job_id, old, new))  # waits for its robots
                continue
            self.moving[job_id] = Move(new, 0, now, old=old)
            busy |= {old, new}
            out += self._send_award(job_id, now, self.moving)
        self.transfers = keep
        return out

    def _send_award(self, job_id: str, now: float, table: dict[str, P]) -> list[Send]:
        """(Re-)send the award of ``job_id`` out in ``table`` (the auction's, or ``moving`` for a transfer)."""
        award = table[job_id]
        award.tries += 1
        award.deadline = now + self.timing.confirm_deadline_s
        planned = self.planned.get(award.robot, []) if isinstance(award, Move) else []
        return [Send("inbox", award.robot, Award(sender=self.me, msg_id=self.next_id(), order_id=self.order.order_id,
                                                 round=self.round, robot=award.robot, job=self.jobs[job_id],
                                                 planned=planned))]

    def _expire(self, table: dict[str, P], now: float, live: dict[str, Capabilities]) -> list[Send]:
        """Awards of ``table`` not confirmed in time: sent again, or given up (struck and cancelled).

        A given-up auction award leaves its job pooled; a given-up transfer leaves it with its old holder.
        """
        out: list[Send] = []
        for job_id, award in list(table.items()):
            if now < award.deadline:
                continue
            if award.robot in live and award.tries < self.timing.award_retries:
                out += self._send_award(job_id, now, table)
                continue
            self._strike(job_id, award.robot)
            del table[job_id]
            # it may have confirmed into a lost message: make sure it lets the job go
            out.append(Send("inbox", award.robot, Cancel(sender=self.me, msg_id=self.next_id(),
                                                         order_id=self.order.order_id, job_id=job_id,
                                                         robot=award.robot)))
        return out

    def _awarding_over(self, now: float) -> None:
        """The round's last award settled (confirmed, declined, given up): the next round may open."""
        if self.phase == "awarding" and not self.pending:
            self.phase, self.deadline = "idle", now

    def _strike(self, job_id: str, robot: str) -> None:
        self.strikes[(job_id, robot)] = self.strikes.get((job_id, robot), 0) + 1

    # --- what arrives ---------------------------------------------------------------------

    def state_worth_repeating(self, now: float, quiet_s: float = STATE_QUIET_S) -> bool:
        """Repeat the state while the order is open and for ``quiet_s`` after its last change."""
        return not self.allocated() or now - self.changed_at < quiet_s

    def state(self) -> OrderState:
        return OrderState(sender=self.me, msg_id=self.next_id(), order_id=self.order.order_id, tenderer=self.me,
                          assigned=dict(self.assigned), pool=sorted(self.pool), unassignable=list(self.unassignable),
                          settled=self.settled(),
                          pending={**{j: a.robot for j, a in self.pending.items()},
                                   **{j: m.robot for j, m in self.moving.items()}},
                          epoch=self.epoch, done=self.finished(), planned=dict(self.planned))

    def on_answer(self, msg: Bid | NoBid) -> None:
        if self.phase == "collecting" and msg.round == self.round and msg.robot in self.expected:
            self.answers.setdefault(msg.robot, msg)

    def on_confirm(self, msg: Confirm, now: float) -> list[Send]:
        owner = self.assigned.get(msg.job_id)
        if owner == msg.robot:  # duplicate confirmation
            return []
        move = self.moving.get(msg.job_id)
        if move is not None and move.robot == msg.robot:  # a transfer's new holder: the old one lets go
            del self.moving[msg.job_id]
            self.assigned[msg.job_id] = msg.robot
            self.confirmed_at[msg.job_id] = now
            self.former.setdefault(msg.job_id, set()).add(move.old)
            self.changed_at = now
            out = [Send("inbox", move.old, Cancel(sender=self.me, msg_id=self.next_id(), order_id=self.order.order_id,
                                                  job_id=msg.job_id, robot=move.old,
                                                  planned=self.planned.get(move.old, []))),
                   Send("news", self.order.order_id, Awarded(sender=self.me, msg_id=self.next_id(),
                                                             order_id=self.order.order_id, round=msg.round,
                                                             awarded={msg.job_id: msg.robot}))]
            self.messages_out += len(out)
            return out
        award = self.pending.get(msg.job_id)
        if award is not None and award.robot == msg.robot:
            self.assigned[msg.job_id] = msg.robot
            self.confirmed_at[msg.job_id] = now
            self.pool.pop(msg.job_id, None)
            self.awards += 1
            self.latencies.append(now - self.opened_at)
            del self.pending[msg.job_id]
            self.round_awarded[msg.job_id] = msg.robot  # told to all when the round's awarding is over
            self._awarding_over(now)
            self.changed_at = now
            return []
        # A late confirmation of an award that timed out: the job is someone else's now,
        # or back in the pool; either way this robot must not keep it.
        self.messages_out += 1
        return [Send("inbox", msg.robot, Cancel(sender=self.me, msg_id=self.next_id(), order_id=self.order.order_id,
                                             job_id=msg.job_id, robot=msg.robot))]

    def on_decline(self, msg: Decline, now: float) -> None:
        move = self.moving.get(msg.job_id)
        if move is not None and move.robot == msg.robot:
            self._strike(msg.job_id, msg.robot)
            del self.moving[msg.job_id]
        award = self.pending.get(msg.job_id)
        if award is not None and award.robot == msg.robot:
            self._strike(msg.job_id, msg.robot)
            del self.pending[msg.job_id]
            self._awarding_over(now)

    def on_robot_lost(self, robot: str, now: float) -> None:
        """Liveliness token gone: its unfinished jobs of this order are tendered again."""
        self.planned.pop(robot, None)  # (the others' planned lists still order what they hold)
        for job_id, owner in list(self.assigned.items()):
            if owner == robot and job_id not in self.completed:
                self.former.setdefault(job_id, set()).add(robot)
                del self.assigned[job_id]
                self.pool[job_id] = self.jobs[job_id]
        self.pending = {j: a for j, a in self.pending.items() if a.robot != robot}
        self._awarding_over(now)
        self.transfers = [t for t in self.transfers if robot not in (t[1], t[2])]
        self.moving = {j: m for j, m in self.moving.items() if robot not in (m.robot, m.old)}
        if self.pool and self.phase == "done":
            self.phase = "idle"
        self.deadline = min(self.deadline, now)
        self.changed_at = now

    def may_report(self, robot: str, job_id: str) -> bool:
        """Whether ``robot`` may report on ``job_id``: its holder, a former holder, or an
        award or transfer to it in flight (its confirmation may still be on the way)."""
        move = self.moving.get(job_id)
        return (self.assigned.get(job_id) == robot or robot in self.former.get(job_id, ())
                or (job_id in self.pending and self.pending[job_id].robot == robot) or job_id not in self.jobs
                or (move is not None and move.robot == robot))

    def on_progress(self, msg: Progress) -> None:
        if msg.job_id in self.jobs and self.assigned.get(msg.job_id) == msg.robot:
            self.started.add(msg.job_id)

    def on_result(self, msg: Result, now: float = 0.0) -> list[Send]:
        """Execution feedback: formula (7) for the contractor and the job's kind."""
        if msg.job_id in self.completed or msg.job_id not in self.jobs:
            return []
        out: list[Send] = []
        holder = self.assigned.get(msg.job_id)
        if holder != msg.robot:
            if not msg.completed:
                return []  # a failure report from a robot that no longer holds the job
            # it finished a job that a transfer had just given to someone else: the work
            # is done, so the other copy is withdrawn
            if holder is not None:
                out.append(Send("inbox", holder, Cancel(sender=self.me, msg_id=self.next_id(),
                                                    order_id=self.order.order_id, job_id=msg.job_id, robot=holder)))
            if self.pending.pop(msg.job_id, None) is not None:
                self._awarding_over(now)
            self.moving.pop(msg.job_id, None)
            self.pool.pop(msg.job_id, None)
            self.assigned[msg.job_id] = msg.robot
            self.changed_at = max(self.changed_at, now)
        kind = self.jobs[msg.job_id].kind
        cp = self.credit_params
        old = self.credit.get((msg.robot, kind), cp.initial)
        new = update_credit(old, msg.completed, cp.xi, cp.beta)
        self.credit[(msg.robot, kind)] = new
        if msg.completed:
            self.completed.add(msg.job_id)
            if self.finished():
                self.changed_at = max(self.changed_at, now)  # repeat the state: the peers learn it is done
        else:  # failed: back to the pool
            del self.assigned[msg.job_id]
            self.pool[msg.job_id] = self.jobs[msg.job_id]
            if self.phase == "done":
                self.phase = "idle"
        out.append(Send("news", self.order.order_id, CreditUpdate(sender=self.me, msg_id=self.next_id(),
                                                               robot=msg.robot, kind=kind, credit=new)))
        self.messages_out += len(out)
        return out

    @classmethod
    def take_over(cls, order: Order, me: str, held: dict[str, str], next_id: Callable[[], str],
                  **kw: object) -> OrderTender:
        """Resume an order whose tenderer died, from what the live robots hold (job -> robot)."""
        jobs = {j.job_id: j for j in order.jobs}
        assigned = {j: r for j, r in held.items() if j in jobs}
        pool = {j: spec for j, spec in jobs.items() if j not in assigned}
        return cls(order=order, me=me, next_id=next_id, pool=pool, assigned=assigned, **kw)  # type: ignore[arg-type]
