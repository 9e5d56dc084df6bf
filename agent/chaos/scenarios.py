"""The named scenarios of ``tendernet chaos``: a fault schedule, message faults, drops.

``known`` names the issue-8 mechanism a scenario needs and the runtime does not have yet:
such a scenario is *expected to fail today* (its test in ``tests/chaos/`` is a strict
xfail, which turns into a failure the day the mechanism makes it pass).  The others hold
today and must keep holding.
"""

from __future__ import annotations

from dataclasses import dataclass

from tendernet.agent.chaos.faults import ProcessFault, parse_fault
from tendernet.protocol.faults import parse_faults

__all__ = ["SCENARIOS", "Scenario", "by_name"]


@dataclass(frozen=True)
class Scenario:
    name: str
    about: str
    faults: tuple[ProcessFault, ...] = ()
    messages: str = ""  # a tendernet.protocol.faults spec applied by every agent's bus
    drop: float = 0.0  # every agent's --drop
    known: str = ""  # the missing mechanism it needs (expected to fail today), "" if it holds

    def __post_init__(self) -> None:
        parse_faults(self.messages)  # a typo in a shipped scenario fails at import, not in a campaign
        if not 0.0 <= self.drop < 1.0:
            raise ValueError(f"scenario {self.name}: drop {self.drop} not in [0, 1)")

    @property
    def netns(self) -> bool:
        return any(f.needs_netns for f in self.faults)

    def describe(self) -> str:
        parts = [str(f) for f in self.faults]
        if self.messages:
            parts.append(f"messages {self.messages}")
        if self.drop:
            parts.append(f"drop {self.drop:g}")
        return "; ".join(parts) or "no fault"


def _s(name: str, about: str, *faults: str, messages: str = "", drop: float = 0.0, known: str = "") -> Scenario:
    return Scenario(name, about, tuple(parse_fault(f) for f in faults), messages, drop, known)


# Built since (issue 8): fencing by epoch, the tenderers' audit, journal generations, duplicate
# identity refusal, re-submission by a restarted tenderer, a resumed robot's new session.
# reorder failed once (1 run of 5) and held in 20 runs since; it is campaign only.
# partition-tenderer failed now and then (1 of 14, then 0 of 28, then 1 of 2 with seed 3001 at
# 6 x 30): a robot whose view flapped as the link healed believed a robot that tendered nothing
# and refused the successor's cancels; authority now follows stated claims (roles/election.py,
# outranks), and it held in 20 of 20 runs since (seeds 3000-3009, 4000-4009 at 6 x 30).

SCENARIOS: tuple[Scenario, ...] = (
    _s("drop-10", "every agent drops 10 % of what it sends", drop=0.1),
    _s("drop-30", "every agent drops 30 % of what it sends", drop=0.3),
    _s("delay", "every message 10-60 ms late", messages="delay=0.01~0.05"),
    _s("duplicate", "30 % of messages sent twice, the copy up to 50 ms later", messages="dup=0.3/0.05"),
    _s("reorder", "30 % of messages held back 100 ms, later ones overtake them", messages="reorder=0.3/0.1"),
    _s("messages", "delay, duplication and reordering together, 5 % drops",
       messages="delay=0.005~0.02; dup=0.2/0.05; reorder=0.2/0.1; drop=0.05"),
    _s("kill-bidder", "SIGKILL a bidder as the order starts", "kill:bidder@start"),
    _s("kill-contractor", "SIGKILL the robot holding the most jobs, mid-allocation", "kill:contractor@allocating"),
    _s("kill-contractor-settled", "SIGKILL the robot holding the most jobs, once settled",
       "kill:contractor@settled"),
    _s("kill-tenderer", "SIGKILL the order's tenderer mid-allocation", "kill:tenderer@allocating"),
    _s("kill-tenderer-settled", "SIGKILL the order's tenderer once settled", "kill:tenderer@settled"),
    _s("restart-contractor", "SIGKILL a contractor once settled, restart it with its journal 3 s later",
       "restart:contractor@settled/3"),
    _s("restart-tenderer", "SIGKILL the tenderer mid-allocation, restart it with its journal 2 s later (10 % drops)",
       "restart:tenderer@allocating/2", drop=0.1),  # failed before main's fixes (RESUME)
    _s("stop-contractor", "SIGSTOP a contractor for 6 s (past the 2 s lease) once settled, then SIGCONT",
       "stop:contractor@settled/6"),  # failed in 2 of 10 runs before the resumed robot reopened its session
    _s("stop-tenderer", "SIGSTOP the tenderer for 6 s mid-allocation, then SIGCONT",
       "stop:tenderer@allocating/6"),  # failed before main's fixes (FENCING)
    _s("stop-tenderer-settled", "SIGSTOP the tenderer for 6 s once settled, then SIGCONT",
       "stop:tenderer@settled/6"),
    _s("partition-tenderer", "the tenderer's host link down for 6 s mid-allocation, then up",
       "cut:tenderer@allocating/6"),
    _s("partition-contractor", "a contractor's host link down for 6 s once settled, then up",
       "cut:contractor@settled/6"),
    _s("partition-half", "half the fleet on another bridge for 6 s mid-allocation, then joined",
       "split:half@allocating/6"),
    _s("fleet-restart", "every agent stopped once settled and started again with its journal",
       "fleet-restart:contractor@settled/1"),
    _s("journal-truncate", "fleet restart, the contractor's journal cut short (a torn write)",
       "fleet-restart:contractor@settled/1:truncate"),  # failed before main's fixes (JOURNAL)
    _s("journal-empty", "fleet restart, the contractor's journal empty",
       "fleet-restart:contractor@settled/1:empty"),
    _s("journal-garbage", "fleet restart, the contractor's journal random bytes",
       "fleet-restart:contractor@settled/1:garbage"),
    _s("duplicate-id", "a second agent with a live robot's id on another endpoint, before the order",
       "impostor:any@ready"),  # failed before main's fixes (IDENTITY)
)

_BY_NAME = {s.name: s for s in SCENARIOS}


def by_name(name: str) -> Scenario:
    try:
        return _BY_NAME[name]
    except KeyError:
        raise KeyError(f"unknown scenario {name!r} (one of: all, {', '.join(_BY_NAME)})") from None
