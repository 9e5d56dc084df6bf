"""The named scenarios of ``tendernet chaos``: a fault schedule, message faults, drops.

``known`` names the issue-8 mechanism a scenario needs and the runtime does not have yet:
such a scenario is *expected to fail today* (its test in ``tests/chaos/`` is a strict
xfail, which turns into a failure the day the mechanism makes it pass).  The others hold
today and must keep holding.

``ci`` says whether CI runs it (``tests/chaos/test_scenarios.py`` parametrizes from it, with
CI's shorter windows); a scenario CI leaves to the campaign says why in ``why_not_ci``.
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
    ci: bool = True  # CI runs it (tests/chaos/test_scenarios.py); else campaign only
    why_not_ci: str = ""  # with ci=False, why CI leaves it to the campaign

    def __post_init__(self) -> None:
        parse_faults(self.messages)  # a typo in a shipped scenario fails at import, not in a campaign
        if not 0.0 <= self.drop < 1.0:
            raise ValueError(f"scenario {self.name}: drop {self.drop} not in [0, 1)")
        if self.ci == bool(self.why_not_ci.strip()):
            raise ValueError(f"scenario {self.name}: a scenario CI does not run says why (why_not_ci), "
                             "and only such a one")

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


def _s(name: str, about: str, *faults: str, messages: str = "", drop: float = 0.0, known: str = "",
       ci: bool = True, why_not_ci: str = "") -> Scenario:
    return Scenario(name, about, tuple(parse_fault(f) for f in faults), messages, drop, known, ci, why_not_ci)


# Why CI leaves a scenario to the campaign: CI runs each on one seed with shorter windows
# (a fix must converge within 12 s), so a scenario that fails now and then for a reason not
# yet found, or converges near 12 s, would make a flaky check that keeps every fix from
# landing; and CI's time budget keeps the variants of a fault it already runs.
BUDGET = "CI's time budget (each scenario is a real fleet for up to a minute)"


# Built since (issue 8): fencing by epoch, the tenderers' audit, journal generations, duplicate
# identity refusal, re-submission by a restarted tenderer, a resumed robot's new session.
# reorder failed once (1 run of 5) and held in 20 runs since; it is campaign only.
# stop-contractor left 7-8 re-awarded jobs doubly held in 1 CI run of 3 and 2 campaign runs of
# 10 (a resumed session blind to its peers' tokens); it held in 12 of 12 with CI's windows
# once the robot reopens its session, and is in CI.  partition-contractor held in 12 of 12 runs
# since the fixes (5 + 5 in the two campaigns of 2026-12-13), converging 2.3-3.7 s after the
# heal: in CI (skipped without root).  Every scenario in CI failed on the base the chaos branch
# started from (27e3814) where the issue said so, and holds on main since its issue-8 fixes
# (3 seeds each, 5 x 24 and 6 x 30).
# partition-tenderer failed now and then (1 of 14, then 0 of 28, then 1 of 2 with seed 3001 at
# 6 x 30): a robot whose view flapped as the link healed believed a robot that tendered nothing
# and refused the successor's cancels; authority now follows stated claims (roles/election.py,
# outranks), and it held in 20 of 20 runs since (seeds 3000-3009, 4000-4009 at 6 x 30).

SCENARIOS: tuple[Scenario, ...] = (
    _s("drop-10", "every agent drops 10 % of what it sends", drop=0.1),
    _s("drop-30", "every agent drops 30 % of what it sends", drop=0.3),
    _s("delay", "every message 10-60 ms late", messages="delay=0.01~0.05",
       ci=False, why_not_ci=f"{BUDGET}; duplicate, drop-10 and drop-30 are CI's message faults"),
    _s("duplicate", "30 % of messages sent twice, the copy up to 50 ms later", messages="dup=0.3/0.05"),
    _s("reorder", "30 % of messages held back 100 ms, later ones overtake them", messages="reorder=0.3/0.1",
       ci=False, why_not_ci="lost jobs in 1 run of 5, held in 20 since (and 5 of 5 on the h8 branch, the failing "
                            "seed 101 included), the failure neither reproduced nor diagnosed: a flaky CI check"),
    _s("messages", "delay, duplication and reordering together, 5 % drops",
       messages="delay=0.005~0.02; dup=0.2/0.05; reorder=0.2/0.1; drop=0.05",
       ci=False, why_not_ci="it reorders too: out of CI with reorder (which lost jobs in 1 run of 5)"),
    _s("kill-bidder", "SIGKILL a bidder as the order starts", "kill:bidder@start"),
    _s("kill-contractor", "SIGKILL the robot holding the most jobs, mid-allocation", "kill:contractor@allocating"),
    _s("kill-contractor-settled", "SIGKILL the robot holding the most jobs, once settled",
       "kill:contractor@settled", ci=False, why_not_ci=f"{BUDGET}; kill-contractor (mid-allocation) is CI's"),
    _s("kill-tenderer", "SIGKILL the order's tenderer mid-allocation", "kill:tenderer@allocating"),
    _s("kill-tenderer-settled", "SIGKILL the order's tenderer once settled", "kill:tenderer@settled",
       ci=False, why_not_ci=f"{BUDGET} (out since 3531b42); kill-tenderer (mid-allocation) is CI's"),
    _s("restart-contractor", "SIGKILL a contractor once settled, restart it with its journal 3 s later",
       "restart:contractor@settled/3"),
    _s("restart-tenderer", "SIGKILL the tenderer mid-allocation, restart it with its journal 2 s later (10 % drops)",
       "restart:tenderer@allocating/2", drop=0.1),  # failed before main's fixes (RESUME)
    _s("stop-contractor", "SIGSTOP a contractor for 6 s (past the 2 s lease) once settled, then SIGCONT",
       "stop:contractor@settled/6"),  # failed in 2 of 10 runs before the resumed robot reopened its session
    _s("stop-tenderer", "SIGSTOP the tenderer for 6 s mid-allocation, then SIGCONT",
       "stop:tenderer@allocating/6"),  # failed before main's fixes (FENCING)
    _s("stop-tenderer-settled", "SIGSTOP the tenderer for 6 s once settled, then SIGCONT",
       "stop:tenderer@settled/6", ci=False, why_not_ci=f"{BUDGET}; stop-tenderer (mid-allocation) is CI's"),
    _s("partition-tenderer", "the tenderer's host link down for 6 s mid-allocation, then up",
       "cut:tenderer@allocating/6"),
    _s("partition-contractor", "a contractor's host link down for 6 s once settled, then up",
       "cut:contractor@settled/6"),
    _s("partition-half", "half the fleet on another bridge for 6 s mid-allocation, then joined",
       "split:half@allocating/6",
       ci=False, why_not_ci="held in 12 of 12 but converges up to 11 s after its heal at 6 x 30, too near CI's "
                            "12 s window"),
    _s("fleet-restart", "every agent stopped once settled and started again with its journal",
       "fleet-restart:contractor@settled/1"),
    _s("journal-truncate", "fleet restart, the contractor's journal cut short (a torn write)",
       "fleet-restart:contractor@settled/1:truncate"),  # failed before main's fixes (JOURNAL)
    _s("journal-empty", "fleet restart, the contractor's journal empty",
       "fleet-restart:contractor@settled/1:empty",
       ci=False, why_not_ci=f"{BUDGET}; journal-truncate and journal-garbage are CI's damaged journals"),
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
