"""Agents on the fake network with several awards per round ([timing] awards_per_round).

Every job must end held by exactly one robot through losses, a tenderer's death with
awards in flight, and a winner's death before it confirmed.
"""

from __future__ import annotations

import pytest

from tendernet.agent.roles.election import ranking
from tendernet.protocol.fleet import TimingSettings
from tests.unit.runtime.test_agent_loop import Rig, six_jobs

SEVERAL = TimingSettings(bid_deadline_s=1.0, confirm_deadline_s=0.5, awards_per_round=3)


def awards_out(rig: Rig, at_least: int, max_sweeps: int = 400) -> None:
    """Sweep until the order's tenderer has ``at_least`` awards out at once."""
    for _ in range(max_sweeps):
        tender = rig.tender("o1")
        if tender is not None and len(tender.pending) >= at_least:
            return
        rig.sweep(0.01)
    pytest.fail(f"never {at_least} awards out at once: {rig.describe()}")


def test_a_round_awards_several_jobs_and_each_ends_held_once():
    rig = Rig(timing=SEVERAL)
    for _ in range(5):
        rig.sweep()
    rig.submit(six_jobs())
    awards_out(rig, 2)
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=60)
    assert rig.tender("o1").round < 6 + 1  # fewer rounds than jobs (one more finds the pool empty)


@pytest.mark.parametrize("seed", range(3))
def test_with_20_percent_lost_and_several_awards_per_round_every_job_is_held_exactly_once(seed):
    rig = Rig(drop=0.2, seed=seed, timing=SEVERAL)
    rig.allocate_six(max_s=300)
    assert rig.net.lost > 0
    for _ in range(200):
        rig.sweep()
    assert rig.allocated_once("o1"), rig.describe()


def test_the_tenderer_dies_with_several_awards_out_and_its_successor_finishes_the_order():
    rig = Rig(timing=SEVERAL)
    for _ in range(5):
        rig.sweep()
    rig.submit(six_jobs())
    awards_out(rig, 2)
    first, second = ranking("o1", rig.agents)[:2]
    rig.kill(first)
    rig.run_until(lambda: "o1" in rig.agents[second].book.tenders and rig.allocated_once("o1"), max_s=120)
    for _ in range(100):
        rig.sweep()
    assert rig.allocated_once("o1"), rig.describe()
    assert sorted(rig.holders("o1")) == [f"j{k}" for k in range(6)]


def test_a_winner_that_dies_before_confirming_loses_only_its_own_award():
    rig = Rig(timing=SEVERAL)
    for _ in range(5):
        rig.sweep()
    rig.submit(six_jobs())
    awards_out(rig, 2)
    tender = rig.tender("o1")
    tenderer = ranking("o1", rig.agents)[0]
    victim = next(a.robot for a in tender.pending.values() if a.robot != tenderer)
    rig.kill(victim)
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=120)
    assert victim not in {h[0] for h in rig.holders("o1").values()}


def test_the_fleet_file_s_timing_reaches_the_tenderer_and_the_bidder(tmp_path):
    from tendernet.agent.runtime.agent import Agent
    from tendernet.protocol.fleet import load_fleet
    from tests.unit.protocol.test_fleet import BASE, write

    default = load_fleet(write(tmp_path, BASE))
    assert default.timing.awards_per_round == 10 and default.timing.pricing_budget_s == 0.0
    agent = Agent(default, default.robots[0].id)
    assert agent.timing.awards_per_round == 10
    assert agent.bidder.pricing_budget_s == 0.0
    mine = load_fleet(write(tmp_path, BASE + "\n[timing]\nawards_per_round = 1\npricing_budget_s = 0.5\n", "b.toml"))
    agent = Agent(mine, mine.robots[0].id)
    assert agent.timing.awards_per_round == 1 and agent.bidder.pricing_budget_s == 0.5


@pytest.mark.parametrize("seed", range(4))
def test_after_its_transfers_the_fleet_holds_exactly_the_lists_the_improvement_step_planned(monkeypatch, seed):
    """Each robot ends with its planned list, in the planned order (before: the new holder
    re-inserted each transferred job and lost 2-3 % of the searched makespan, 10 x 200)."""
    import numpy as np

    from tendernet.agent.runtime import improvement as agent_module
    from tendernet.protocol.messages import JobSpec, Order

    searched: list[dict[str, list[str]]] = []
    real = agent_module.transfers_of

    def spy(search, routes):
        moves = real(search, routes)
        if moves:  # the robots' open lists as searched: node n + k is job_ids[k]
            searched.append({r: [search.job_ids[node - search.n_robots] for node in route]
                             for r, route in zip(search.robots, routes, strict=True)})
        return moves

    monkeypatch.setattr(agent_module, "transfers_of", spy)
    rng = np.random.default_rng(seed)
    jobs = [JobSpec(job_id=f"j{k}", at=(float(x), float(y))) for k, (x, y) in enumerate(rng.uniform(0, 12, (60, 2)))]
    rig = Rig(timing=SEVERAL)
    for _ in range(5):
        rig.sweep()
    rig.submit(Order(sender="feeder", msg_id="o1.m", order_id="o1", jobs=jobs))
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=120)
    assert searched, "the improvement step proposed no transfer: the test shows nothing"
    for robot, planned in searched[-1].items():
        held = [h.job.job_id for h in rig.agents[robot].bidder.held if h.order_id == "o1"]
        assert held == planned, (robot, held, planned)


def test_a_plan_better_only_by_order_reaches_the_robots_through_the_order_state(monkeypatch):
    """paper-fig10 priced by insertion: the search finds the optimum (makespan 32.476 s) with
    every job where the auction put it, so no transfer; the robots must still take its order
    (before: 0 transfers, and the fleet ended at 36.891 s)."""
    from tendernet.agent.catalog import load_instance
    from tendernet.agent.runtime import improvement as agent_module
    from tendernet.agent.runtime.negotiate import plan_from_contracts
    from tendernet.protocol.messages import JobSpec, Order

    inst = load_instance("paper-fig10")
    searched: list[tuple[list, dict[str, list[str]]]] = []
    real = agent_module.transfers_of

    def spy(search, routes):
        moves = real(search, routes)
        searched.append((moves, {r: [search.job_ids[node - search.n_robots] for node in route]
                                 for r, route in zip(search.robots, routes, strict=True)}))
        return moves

    monkeypatch.setattr(agent_module, "transfers_of", spy)
    rig = Rig(robots={r.id: tuple(r.start) for r in inst.robots},
              timing=TimingSettings(bid_deadline_s=1.0, confirm_deadline_s=0.5))
    for _ in range(5):
        rig.sweep()
    rig.submit(Order(sender="feeder", msg_id="o1.m", order_id="o1",
                     jobs=[JobSpec(job_id=t.id, at=tuple(t.at)) for t in inst.tasks]))
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=120)
    for _ in range(40):  # a state or two (1 s apart)
        rig.sweep()
    moves, planned = searched[-1]
    assert moves == []  # the point of the test: the gain is all in the order
    for robot, jobs in planned.items():
        assert [h.job.job_id for h in rig.agents[robot].bidder.held if h.order_id == "o1"] == jobs
    plan = plan_from_contracts(inst, {r: a.bidder.contracts() for r, a in rig.agents.items()}, "runtime", 0, 0.0,
                               order_ids={"o1"})
    assert plan.makespan_s == pytest.approx(32.476215, abs=1e-5)
