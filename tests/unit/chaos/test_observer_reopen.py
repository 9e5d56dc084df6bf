"""The campaign's observer opens its session again when a running robot stays unseen (issue 8)."""

from __future__ import annotations

from types import SimpleNamespace

from tendernet.agent.chaos.campaign import OBSERVER_BLIND_S, _Run
from tendernet.agent.chaos.observer import Snapshot
from tendernet.protocol.messages import Contracts


class _Proc:
    def __init__(self, running: bool = True) -> None:
        self.running = running

    def poll(self):
        return None if self.running else -9


class _Bus:
    reopened = 0

    def reopen(self) -> None:
        self.reopened += 1


def run_with(live: set[str], answering: set[str], procs: dict[str, _Proc], killed: set[str] = frozenset()) -> _Run:
    run = _Run.__new__(_Run)
    run.config = SimpleNamespace(robots=[SimpleNamespace(id=r) for r in sorted(procs)])
    run.fleet = SimpleNamespace(procs=procs, killed=set(killed))
    run.client = SimpleNamespace(bus=_Bus())
    run.events, run.t0 = [], 0.0
    run.unseen_since, run.observer_reopened_at = {}, -1e9
    run.snap = Snapshot(0.0, frozenset(live), tuple(Contracts(sender=r, msg_id="m", robot=r, contracts=[])
                                                    for r in sorted(answering)))
    return run


def test_a_running_robot_unseen_past_the_window_makes_the_observer_reopen_once():
    procs = {"r1": _Proc(), "r2": _Proc(), "r3": _Proc()}
    run = run_with({"r1", "r2", "r3"}, {"r1", "r2"}, procs)  # r3's token is seen, its answer never comes
    run._observer_sees_all(10.0)
    run._observer_sees_all(10.0 + OBSERVER_BLIND_S / 2)
    assert run.client.bus.reopened == 0
    run._observer_sees_all(10.0 + OBSERVER_BLIND_S)
    assert run.client.bus.reopened == 1 and "r3" in run.events[-1]
    run._observer_sees_all(10.0 + 2 * OBSERVER_BLIND_S)  # rate-limited
    assert run.client.bus.reopened == 1


def test_killed_or_exited_robots_and_seen_ones_do_not_count():
    procs = {"r1": _Proc(), "r2": _Proc(running=False), "r3": _Proc()}
    run = run_with({"r1"}, {"r1"}, procs, killed={"r3"})
    for t in (0.0, 10.0, 20.0):
        run._observer_sees_all(t)
    assert run.client.bus.reopened == 0
