"""The loop's guards that no test caught when switched off (review of 798cb07, surviving mutants).

* the events handled per step are bounded (``MAX_EVENTS_PER_STEP``): a flood cannot starve
  the timers that follow in the same step;
* the improvement step leaves the plan as it is when a live robot did not answer the
  contracts query (a search on partial lists would move jobs it cannot see);
* a take-over claims an epoch above every claim heard: in a chain of take-overs the third
  tenderer's epoch is above the second's, so its states fence both former tenderers.
"""

from __future__ import annotations

from tendernet.agent.roles.authority import Authority
from tendernet.agent.roles.election import Claim, tenderer_of
from tendernet.agent.runtime.agent import MAX_EVENTS_PER_STEP, Agent
from tendernet.agent.runtime.improvement import ImprovementStep
from tendernet.agent.runtime.orderbook import OrderBook
from tendernet.agent.runtime.queries import PendingQuery
from tendernet.protocol.bus import BusEvent
from tendernet.protocol.messages import Capabilities, Contracts, HeldContract, JobSpec
from tests.fakes import FakeClock, FakeNetwork
from tests.unit.runtime.test_agent_loop import Rig, StubTender, fleet_config


def test_a_step_handles_at_most_its_bound_of_events_and_the_rest_waits_for_the_next():
    net = FakeNetwork()
    agent = Agent(fleet_config(), "r1", clock=FakeClock(100.0))
    bus = agent.open(bus=net.bus("r1"))
    agent.step(0)  # its own token and history
    for _ in range(MAX_EVENTS_PER_STEP + 7):
        bus.events.put_nowait(BusEvent("wake", ""))
    agent.step(0)
    assert bus.events.qsize() == 7  # the timers ran after MAX_EVENTS_PER_STEP events; 7 wait
    agent.step(0)
    assert bus.events.qsize() == 0


class Recording:
    """An Improver that records what was submitted and answers nothing."""

    def __init__(self) -> None:
        self.submitted: list[str] = []
        self.failures: list[str] = []

    def warm(self) -> None: ...

    def submit(self, tag, search, seed, budget_s) -> None:
        self.submitted.append(tag)

    def done(self, now):
        return []

    def close(self) -> None: ...


def _caps(robot: str, x: float) -> Capabilities:
    return Capabilities(sender=robot, msg_id=f"{robot}.c", robot=robot, capabilities={"move": 1.0}, speed=1.0,
                        position=(x, 0.0))


def test_the_improvement_step_leaves_the_plan_when_a_live_robot_did_not_answer():
    improver = Recording()
    step = ImprovementStep(improver, "euclidean")
    tender = StubTender("o1")
    live = {"r1": _caps("r1", 0.0), "r2": _caps("r2", 5.0), "r3": _caps("r3", 9.0)}
    held = {"r1": [(1.0, 0.0), (8.0, 0.0)], "r2": [(4.0, 0.0), (6.0, 0.0)]}  # a poor plan: worth searching
    partial = {r: Contracts(sender=r, msg_id=f"{r}.l", robot=r, contracts=[
        HeldContract(order_id="o1", job=JobSpec(job_id=f"{r}j{k}", at=at), tenderer="r1") for k, at in enumerate(p)])
        for r, p in held.items()}
    tender.assigned = {h.job.job_id: r for r, c in partial.items() for h in c.contracts}
    step.start("o1", tender, partial, live, seed=lambda: 1, now=0.0)
    assert ("start_transfers", []) in tender.calls  # the plan stays: nothing to transfer
    assert improver.submitted == [] and "o1" not in step.searching
    step.start("o1", tender, {**partial, "r3": Contracts(sender="r3", msg_id="r3.l", robot="r3", contracts=[])},
               live, seed=lambda: 1, now=0.0)
    assert improver.submitted == ["o1"]  # every live robot answered: the search runs


def test_the_take_over_epoch_is_above_every_claim_heard():
    book = OrderBook()
    authority = Authority("r3", book, {"r1", "r2", "r3"}, lambda: (), 1.0)
    assert authority.take_over_epoch("o1", succession=False) == 0  # a fresh order: the first tenderer
    assert authority.take_over_epoch("o1", succession=True) == 1  # above a predecessor never heard
    book.record("o1").claim = Claim(4, "r2")
    assert authority.take_over_epoch("o1", succession=True) == 5
    assert authority.take_over_epoch("o1", succession=False) == 5


def test_a_chain_of_take_overs_raises_the_epoch_each_time():
    rig = Rig(robots={"r1": (0.0, 0.0), "r2": (10.0, 0.0), "r3": (5.0, 8.0), "r4": (2.0, 9.0)})
    rig.allocate_six()
    epochs = [rig.tender("o1").epoch]
    for _ in range(2):  # the tenderer dies, its successor takes over; then the successor dies
        rig.kill(tenderer_of("o1", rig.live))
        rig.run_until(lambda: rig.allocated_once("o1"), max_s=60)
        epochs.append(rig.tender("o1").epoch)
    assert epochs == [0, 1, 2]
    # every live peer believes the last one, at its epoch
    last = tenderer_of("o1", rig.live)
    assert all(a.book.claim("o1") == Claim(2, last) for r, a in rig.live.items())


def test_the_bidder_s_generator_is_drawn_only_for_a_search_that_is_submitted():
    """A search seed comes from the bidder's generator; a query whose lists were partial must
    not advance it (the bidder's later prices, and seeded runs, would differ)."""
    rig = Rig()
    rig.allocate_six()
    tenderer = rig.agents[rig.tender("o1").me]
    state = tenderer.bidder.rng.bit_generator.state
    tender = rig.tender("o1")
    tender.improved = False  # (as if it had not been improved yet: it wants the step)
    # the improvement query ends with no peer's reply: only the tenderer's own list
    tenderer._finish_query(PendingQuery("improve", "o1", deadline=0.0), rig.clock())
    assert tenderer.bidder.rng.bit_generator.state == state


def test_records_of_orders_never_received_go_once_nothing_of_them_is_held():
    book = OrderBook()
    book.confirmed("o9", "j", "r2", 5)  # an award of an order whose Order never arrived here
    book.believe("o9", "r2")
    book.drop_orphans(holding={"o9"})
    assert book.get("o9") is not None  # still held: its tenderer and award numbers matter
    book.drop_orphans(holding=set())
    assert book.get("o9") is None and "o9" not in book.forgotten  # gone, and its Order is still welcome
