"""The improvement step off the tenderer's loop (issue 10, part 3), and what the loop does meanwhile.

The search runs in a worker (runtime/improver.py); the loop submits it and goes on: it
answers, awards and tracks liveliness while the search runs, and starts the transfers
when the answer comes back, unless the order changed meanwhile.
"""

from __future__ import annotations

import os
import time

import numpy as np

from tendernet.agent.roles.improve import transfer_search
from tendernet.agent.runtime.improver import InlineImprover, ProcessImprover, run_search
from tendernet.protocol import keys
from tendernet.protocol.messages import Capabilities, Contracts, HeldContract, JobSpec, Order, encode
from tests.unit.runtime.test_agent_loop import FLEET, Rig


class Deferred:
    """An improver whose searches finish only when the test says so (results computed inline)."""

    def __init__(self) -> None:
        self.held: list[tuple[str, list[list[int]] | None]] = []
        self.released = False
        self.failures: list[str] = []
        self.warmed = 0
        self.inline = InlineImprover()

    def warm(self) -> None:
        self.warmed += 1

    def submit(self, tag, search, seed, budget_s) -> None:
        self.inline.submit(tag, search, seed, budget_s)
        self.held += self.inline.done(0.0)

    def done(self, now: float):
        if not self.released:
            return []
        out, self.held = self.held, []
        return out

    def close(self) -> None:
        pass


def _rig_with(improvers: dict[str, Deferred]) -> Rig:
    rig = Rig()
    for r, agent in rig.agents.items():
        agent.improvement.improver = improvers.setdefault(r, Deferred())
    return rig


def _order(order_id: str, n: int) -> Order:
    at = [(float(k % 7), float(k // 7)) for k in range(n)]
    return Order(sender="feeder", msg_id=f"{order_id}.m", order_id=order_id,
                 jobs=[JobSpec(job_id=f"{order_id}j{k}", at=p) for k, p in enumerate(at)])


def test_an_order_is_not_settled_while_its_search_runs_and_the_loop_goes_on_meanwhile():
    improvers: dict[str, Deferred] = {}
    rig = _rig_with(improvers)
    for _ in range(5):
        rig.sweep()
    rig.submit(_order("o1", 9))
    rig.run_until(lambda: rig.tender("o1") is not None and rig.tender("o1").allocated()
                  and rig.agents[rig.tender("o1").me].improvement.searching)
    tender = rig.tender("o1")
    tenderer = rig.agents[tender.me]
    assert improvers[tender.me].warmed == 1  # the worker was started with the tender
    for _ in range(40):  # two seconds of fake time: the search is still out
        rig.sweep()
    assert not tender.settled() and "o1" in tenderer.improvement.searching
    # meanwhile the same loop allocates a second order end to end (its own tenderer may be any robot)
    rig.submit(_order("o2", 4))
    rig.run_until(lambda: rig.tender("o2") is not None and rig.tender("o2").allocated())
    assert not tender.settled()
    for imp in improvers.values():
        imp.released = True
    rig.run_until(lambda: rig.allocated_once("o1") and rig.tender("o1").settled(), max_s=60)
    assert "o1" not in tenderer.improvement.searching


def test_a_search_answered_after_the_order_changed_is_not_applied():
    improvers: dict[str, Deferred] = {}
    rig = _rig_with(improvers)
    for _ in range(5):
        rig.sweep()
    rig.submit(_order("o1", 9))
    rig.run_until(lambda: rig.tender("o1") is not None and rig.agents[rig.tender("o1").me].improvement.searching)
    tender = rig.tender("o1")
    tenderer = rig.agents[tender.me]
    job, holder = next(iter(sorted(tender.assigned.items())))
    other = next(r for r in sorted(rig.agents) if r != holder)
    tender.assigned[job] = other  # the plan moved while the search ran
    improvers[tender.me].released = True
    rig.sweep()
    assert "o1" not in tenderer.improvement.searching
    assert not tender.improved and not tender.transfers  # dropped: asked again on the present plan


def _fleet_lists(n_robots: int = 3, n_jobs: int = 24):
    rng = np.random.default_rng(3)
    robots = [f"r{k}" for k in range(n_robots)]
    caps = {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={"move": 1}, speed=1.0,
                            position=(float(10 * k), 0.0)) for k, r in enumerate(robots)}
    jobs = [JobSpec(job_id=f"j{k}", at=tuple(rng.uniform(0, 30, 2))) for k in range(n_jobs)]
    lists = {r: Contracts(sender=r, msg_id="l", robot=r,
                          contracts=[HeldContract(order_id="o", job=j, tenderer="r0") for j in jobs[k::n_robots]])
             for k, r in enumerate(robots)}
    return caps, lists


def test_the_worker_process_answers_what_the_search_gives_in_process_and_is_gone_after():
    caps, lists = _fleet_lists()
    search = transfer_search("o", caps, lists, "euclidean", objective="makespan")
    assert search is not None
    expected = run_search(search, 7, None)
    imp = ProcessImprover()
    try:
        imp.submit("o", search, 7, None)
        assert imp.done(time.monotonic()) == []  # not answered in the call: it runs elsewhere
        assert imp._proc is not None and imp._proc.pid != os.getpid()
        deadline = time.monotonic() + 60
        got: list = []
        while not got and time.monotonic() < deadline:
            got = imp.done(time.monotonic())
            time.sleep(0.02)
        assert got == [("o", expected)]
        assert imp._proc is None  # idle: told to leave
    finally:
        imp.close()
    assert all(not p.is_alive() for p, _ in imp._retiring)


def test_a_tenderer_state_stamped_before_an_award_does_not_take_the_awarded_job_away(lone):
    agent, peers, clock = lone
    from tests.unit.runtime.test_agent_loop import foreign_order

    order_id = foreign_order(agent)
    tenderer = agent.authority.rightful(order_id)
    job = JobSpec(job_id="j1", at=(1.0, 1.0))
    agent._on_order(Order(sender="feeder", msg_id="f", order_id=order_id, jobs=[job]), clock())
    from tendernet.protocol.messages import Award, OrderState

    award = Award(sender=tenderer, msg_id="a", order_id=order_id, round=1, robot="r1", job=job, seq=10)
    peers[tenderer].put(keys.inbox(FLEET, tenderer, "r1"), encode(award))
    agent.step(0)
    assert agent.bidder.holds(order_id, "j1")
    # a state from before the award (it gives the job to nobody in particular: still in the pool,
    # then to another robot) arrives late, on its own subscription
    old = OrderState(sender=tenderer, msg_id="s", order_id=order_id, tenderer=tenderer, assigned={"j1": "r3"},
                     pool=[], seq=5)
    peers[tenderer].put(keys.news(FLEET, tenderer, order_id), encode(old))
    agent.step(0)
    assert agent.bidder.holds(order_id, "j1")
    newer = OrderState(sender=tenderer, msg_id="s2", order_id=order_id, tenderer=tenderer, assigned={"j1": "r3"},
                       pool=[], seq=20)
    peers[tenderer].put(keys.news(FLEET, tenderer, order_id), encode(newer))
    agent.step(0)
    assert not agent.bidder.holds(order_id, "j1")  # a state after the award is the truth


def test_the_tenderer_says_settled_in_the_step_the_plan_settles():
    from tendernet.protocol.messages import OrderState, decode

    rig = Rig()
    for _ in range(5):
        rig.sweep()
    rig.submit(_order("o1", 9))
    rig.run_until(lambda: rig.tender("o1") is not None)
    tender = rig.tender("o1")
    bus = rig.agents[tender.me].bus
    for _ in range(2000):
        before = len(bus.puts)
        rig.sweep(0.01)  # a hundredth of the state's repeat period per step
        if tender.settled():
            break
    assert tender.settled()
    states = [m for m in (decode(p) for _, p in bus.puts[before:]) if isinstance(m, OrderState)]
    assert states and states[-1].settled
