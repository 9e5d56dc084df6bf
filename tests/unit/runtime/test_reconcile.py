"""The tenderer's audit (OrderTender.reconcile): the order's state checked against what the
robots hold, repaired when two audits agree (issue 8).  Pure tests on the role, then whole
fleets on the FakeNetwork with the faults the audit exists for."""

from __future__ import annotations

import itertools

import pytest

from tendernet.agent.roles.election import ranking, tenderer_of
from tendernet.agent.roles.tenderer import OrderTender, Pending
from tendernet.agent.runtime.agent import AUDIT_EVERY_S, Agent
from tendernet.agent.runtime.membership import MUTE_ANNOUNCES
from tendernet.protocol.messages import Cancel, Contracts, HeldContract, JobSpec, Order
from tests.unit.runtime.test_agent_loop import Rig

JOBS = [JobSpec(job_id=f"j{k}", at=(float(k), 0.0)) for k in range(4)]
ORDER = Order(sender="feeder", msg_id="m", order_id="o", jobs=JOBS)


def tender(assigned: dict[str, str]) -> OrderTender:
    ids = itertools.count()
    t = OrderTender(order=ORDER, me="t", next_id=lambda: f"t.{next(ids)}", assigned=dict(assigned),
                    pool={j.job_id: j for j in JOBS if j.job_id not in assigned})
    t.improved = True
    return t


def lists(holdings: dict[str, list[str]], done: dict[str, list[str]] | None = None) -> dict[str, Contracts]:
    done = done or {}
    spec = {j.job_id: j for j in JOBS}
    robots = set(holdings) | set(done)
    return {r: Contracts(sender=r, msg_id="x", robot=r, contracts=[
        *(HeldContract(order_id="o", job=spec[j], tenderer="t", done=True) for j in done.get(r, [])),
        *(HeldContract(order_id="o", job=spec[j], tenderer="t") for j in holdings.get(r, []))]) for r in robots}


ALL = {"j0": "a", "j1": "a", "j2": "b", "j3": "b"}


def test_an_agreeing_fleet_needs_no_repair():
    t = tender(ALL)
    for _ in range(3):
        assert t.reconcile(lists({"a": ["j0", "j1"], "b": ["j2", "j3"]}), 1.0) == []
    assert t.repairs == 0 and t.assigned == ALL


def test_an_orphan_is_tendered_again_only_when_two_audits_agree():
    t = tender(ALL)
    truth = lists({"a": ["j0"], "b": ["j2", "j3"]})  # a lost j1 (its journal, say)
    assert t.reconcile(truth, 1.0) == [] and t.assigned == ALL  # once: maybe a snapshot in flux
    assert t.reconcile(truth, 3.0) == []
    assert "j1" not in t.assigned and "j1" in t.pool and t.repairs == 1 and t.changed_at == 3.0


def test_a_finding_that_does_not_repeat_is_forgotten():
    t = tender(ALL)
    t.reconcile(lists({"a": ["j0"], "b": ["j2", "j3"]}), 1.0)
    t.reconcile(lists({"a": ["j0", "j1"], "b": ["j2", "j3"]}), 2.0)  # it was a confirmation on its way
    t.reconcile(lists({"a": ["j0"], "b": ["j2", "j3"]}), 3.0)
    assert t.assigned == ALL and t.repairs == 0


def test_a_duplicate_holder_is_sent_a_cancel_and_the_holder_keeps_it():
    t = tender(ALL)
    both = lists({"a": ["j0", "j1"], "b": ["j2", "j3", "j1"]})  # b came back from a freeze with j1
    t.reconcile(both, 1.0)
    out = t.reconcile(both, 2.0)
    assert [(s.target, s.msg.job_id) for s in out] == [("b", "j1")] and isinstance(out[0].msg, Cancel)
    assert t.assigned == ALL


def test_a_job_held_by_another_robot_than_believed_is_adopted():
    t = tender(ALL)
    moved = lists({"a": ["j0"], "b": ["j1", "j2", "j3"]})
    t.reconcile(moved, 1.0)
    t.reconcile(moved, 2.0)
    assert t.assigned["j1"] == "b" and not t.pool


def test_a_pooled_job_a_robot_holds_is_adopted_not_tendered_twice():
    t = tender({k: v for k, v in ALL.items() if k != "j3"})
    held = lists({"a": ["j0", "j1"], "b": ["j2", "j3"]})
    t.reconcile(held, 1.0)
    t.reconcile(held, 2.0)
    assert t.assigned["j3"] == "b" and "j3" not in t.pool


def test_a_job_reported_done_is_completed_not_tendered_again():
    t = tender(ALL)
    report = lists({"a": ["j0"], "b": ["j2", "j3"]}, done={"a": ["j1"]})
    t.reconcile(report, 1.0)
    t.reconcile(report, 2.0)
    assert "j1" in t.completed and "j1" not in t.pool


def test_jobs_in_flight_or_of_a_silent_holder_are_left_alone():
    t = tender(ALL)
    t.pending = {"j1": Pending("a", 1, 5.0)}  # an award out: its confirmation may be on its way
    silent = lists({"a": ["j0"]})  # b did not answer
    for now in (1.0, 2.0, 3.0):
        assert t.reconcile(silent, now) == []
    assert t.assigned == ALL and t.repairs == 0


# --- fleets on the fake network ----------------------------------------------------------------


def restart(rig: Rig, robot: str, held: list | None = None, recovering: bool = False) -> Agent:
    """The robot's process comes back: with ``held`` (its journal) or with nothing."""
    agent = Agent(rig.cfg, robot, seed=7, clock=rig.clock)
    agent.bidder.held = list(held or [])
    if recovering:
        agent.journal.recovering = True
    agent.open(bus=rig.net.bus(f"{robot}-again"))
    rig.agents[robot] = agent
    rig.dead.discard(robot)
    return agent


def test_a_contractor_that_lost_its_list_without_leaving_has_its_jobs_tendered_again():
    """Its token never lapsed (a restart faster than the lease, a driver reset), so nothing
    re-tendered its jobs: they were held by nobody, for ever."""
    rig = Rig()
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    victim = next(r for r in rig.agents if r != tenderer and rig.agents[r].bidder.held)
    lost = [h.job.job_id for h in rig.agents[victim].bidder.held]
    rig.agents[victim].bidder.held = []
    rig.agents[victim].bidder._changed()
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=8 * AUDIT_EVERY_S)
    assert all(len(rig.holders("o1")[j]) == 1 for j in lost)
    assert rig.agents[tenderer].book.tenders["o1"].repairs >= len(lost)


def test_a_contractor_frozen_past_its_lease_comes_back_and_nothing_is_held_twice():
    """Its token lapses (re-tendered to the others), then it resumes with its old list."""
    rig = Rig()
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    victim = next(r for r in rig.agents if r != tenderer and rig.agents[r].bidder.held)
    stale = list(rig.agents[victim].bidder.held)
    rig.kill(victim)
    rig.run_until(lambda: all(len(h) == 1 for h in rig.holders("o1").values())
                  and rig.agents[tenderer].book.tenders["o1"].allocated(), max_s=60)
    restart(rig, victim, held=stale)  # SIGCONT: the same list, as if nothing had happened
    orders, rig.orders = rig.orders, []
    rig.run_until(lambda: all(len(h) == 1 for h in rig.holders("o1").values()), max_s=8 * AUDIT_EVERY_S)
    rig.orders = orders
    assert sum(len(h) for h in rig.holders("o1").values()) == 6


@pytest.mark.parametrize("seed", range(3))
def test_audits_change_nothing_in_a_healthy_fleet(seed):
    rig = Rig(seed=seed)
    rig.allocate_six()
    for _ in range(int(6 * AUDIT_EVERY_S / 0.05)):
        rig.sweep()
    t = rig.tender("o1")
    assert t.repairs == 0 and rig.allocated_once("o1")


def test_after_a_restart_of_the_whole_fleet_a_robot_whose_journal_is_lost_gets_its_jobs_back(tmp_path):
    """Issue 8: after a fleet restart, a corrupted journal meant 'starting empty' and its
    contracts held by nobody (nobody else knew those jobs).  The order's tenderer journals
    the order and submits it again; the new tenderer starts from what the robots hold and
    re-tenders the rest.  (If the tenderer's own journal is lost in both generations, the
    order document is lost with it: only its feeder can submit it again.)"""
    rig = Rig()
    for r, agent in rig.agents.items():
        agent.journal.path = tmp_path / f"{r}.journal.json"
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    victim = next(r for r in rig.agents if r != tenderer and rig.agents[r].bidder.held)
    for agent in rig.agents.values():
        agent.bus.kill()
    for suffix in ("", ".prev"):  # power lost: both generations of the victim's journal garbage
        (tmp_path / f"{victim}.journal.json{suffix}").write_bytes(b"\x00\x01")
    orders, rig.orders = rig.orders, []  # the feeder is long gone
    for r in list(rig.agents):
        agent = Agent(rig.cfg, r, journal_path=tmp_path / f"{r}.journal.json", seed=3, clock=rig.clock)
        agent.open(bus=rig.net.bus(f"{r}-after"))
        rig.agents[r] = agent
    rig.run_until(lambda: all(len(h) == 1 for h in rig.holders("o1").values())
                  and len(rig.holders("o1")) == 6, max_s=20 * AUDIT_EVERY_S)
    rig.orders = orders
    assert not rig.agents[victim].journal.orders and rig.agents[victim].journal.recovering


# --- two tenderers of one order: fencing by epoch -----------------------------------------------


def one_tenderer(rig: Rig, order_id: str) -> list[str]:
    return [r for r, a in rig.live.items() if order_id in a.book.tenders]


def test_a_tenderer_frozen_past_its_lease_steps_down_when_it_comes_back_and_no_job_is_lost():
    """Issue 8: after SIGSTOP/SIGCONT of the tenderer, jobs ended up held by nobody."""
    rig = Rig()
    rig.allocate_six()
    first, second = ranking("o1", rig.agents)[:2]
    rig.freeze(first)
    rig.run_until(lambda: "o1" in rig.agents[second].book.tenders and rig.agents[second].book.tenders["o1"].settled(),
                  max_s=60)
    assert rig.agents[second].book.tenders["o1"].epoch == 1
    rig.thaw()
    orders, rig.orders = rig.orders, []
    rig.run_until(lambda: one_tenderer(rig, "o1") == [second]
                  and all(len(h) == 1 for h in rig.holders("o1").values()) and len(rig.holders("o1")) == 6,
                  max_s=20 * AUDIT_EVERY_S)
    rig.orders = orders
    assert rig.agents[first].book.claimed_by["o1"] == second and rig.agents[first].book.claims["o1"] == (1, second)


def test_a_healed_partition_merges_two_tenderers_of_one_order_into_one():
    """The tenderer cut off with nobody: it gives every job to itself while the others take
    the order over; after the heal the higher epoch tenders and its audit cancels the doubles."""
    rig = Rig(robots={"r1": (0.0, 0.0), "r2": (10.0, 0.0), "r3": (5.0, 8.0), "r4": (2.0, 9.0)})
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    side = {rig.agents[tenderer].bus.name}
    rig.net.partition(side)
    for _ in range(int(10 / 0.05)):  # both sides go on on their own
        rig.sweep()
    others = [r for r in rig.agents if r != tenderer]
    assert len(one_tenderer(rig, "o1")) == 2  # split brain, for now
    assert sorted(h.job.job_id for h in rig.agents[tenderer].bidder.held if h.order_id == "o1") == \
        [f"j{k}" for k in range(6)]  # alone, it gave itself everything
    rig.net.heal()
    orders, rig.orders = rig.orders, []
    rig.run_until(lambda: len(one_tenderer(rig, "o1")) == 1
                  and all(len(h) == 1 for h in rig.holders("o1").values()) and len(rig.holders("o1")) == 6,
                  max_s=20 * AUDIT_EVERY_S)
    rig.orders = orders
    (winner,) = one_tenderer(rig, "o1")
    assert winner in others and all(rig.agents[r].book.claimed_by.get("o1") == winner for r in rig.agents)


def test_a_contractor_resumed_with_a_blind_view_of_the_fleet_lets_its_re_awarded_jobs_go():
    """stop-contractor (1 CI run of 3; 2 of 10 campaign runs): resumed from a freeze past its
    lease, the robot's session kept the DELETEs of its lapsed links but not the PUTs of the new
    ones, so it believed every peer gone for good: it refused the tenderer's cancels and states
    ("from a robot that is not live") and kept its re-awarded jobs.  A robot that finds it was
    frozen past its lease opens its session again, and takes no new work until reconciled."""
    rig = Rig()
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    victim = max((r for r in rig.agents if r != tenderer), key=lambda r: len(rig.agents[r].bidder.held))
    assert rig.agents[victim].bidder.held
    rig.freeze(victim)
    rig.run_until(lambda: rig.agents[tenderer].book.tenders["o1"].allocated()
                  and all(len([r for r in h if r != victim]) == 1 for h in rig.holders("o1").values()), max_s=60)
    assert any(len(h) == 2 for h in rig.holders("o1").values())  # re-awarded, and still on the frozen list
    rig.thaw(blind={victim})
    orders, rig.orders = rig.orders, []
    rig.run_until(lambda: all(len(h) == 1 for h in rig.holders("o1").values()), max_s=10 * AUDIT_EVERY_S)
    rig.orders = orders
    assert rig.agents[victim].members.live == set(rig.agents) and rig.agents[victim].bus.reopened == 1
    assert one_tenderer(rig, "o1") == [tenderer]  # blind, it had taken the order over, and outranked the tenderer


def test_a_tenderer_healed_from_a_partition_with_a_blind_view_merges_all_the_same():
    """partition-tenderer: a healed link can leave a session's liveliness view as a pause does
    (every peer gone, messages flowing).  The tenderer cut off gave itself every job; blind
    after the heal, it refused the new tenderer's states and cancels (from robots "not live")
    and kept them all.  Announcements from robots it believes gone prove its view stale: it
    opens its session again, steps down, and its doubles are cancelled."""
    rig = Rig(robots={"r1": (0.0, 0.0), "r2": (10.0, 0.0), "r3": (5.0, 8.0), "r4": (2.0, 9.0)})
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    rig.net.partition({rig.agents[tenderer].bus.name})
    for _ in range(int(10 / 0.05)):  # both sides go on on their own
        rig.sweep()
    assert len(one_tenderer(rig, "o1")) == 2
    rig.net.heal({rig.agents[tenderer].bus.name})
    orders, rig.orders = rig.orders, []
    rig.run_until(lambda: len(one_tenderer(rig, "o1")) == 1
                  and all(len(h) == 1 for h in rig.holders("o1").values()) and len(rig.holders("o1")) == 6,
                  max_s=20 * AUDIT_EVERY_S)
    rig.orders = orders
    assert rig.agents[tenderer].members.live == set(rig.agents) and rig.agents[tenderer].bus.reopened == 1
    assert one_tenderer(rig, "o1") != [tenderer]


def test_a_robot_resumed_from_a_pause_starts_none_of_its_jobs_until_it_has_reconciled():
    """Its list may have been re-awarded while it was frozen: the next job of it, started at
    once, would be done twice (by it and by the new holder)."""
    rig = Rig(drivers=True)
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    victim = max((r for r in rig.agents if r != tenderer), key=lambda r: len(rig.agents[r].bidder.held))
    assert len(rig.agents[victim].bidder.held) >= 2 and rig.drivers[victim].commands
    rig.freeze(victim)
    rig.run_until(lambda: victim not in rig.agents[tenderer].book.tenders["o1"].assigned.values()
                  and rig.agents[tenderer].book.tenders["o1"].allocated(), max_s=60)
    rig.thaw()
    driver = rig.drivers[victim]
    driver.complete()  # the job it was doing ended while it was away
    before = len(driver.commands)
    for _ in range(int(10 / 0.05)):
        rig.sweep()
        assigned = rig.agents[tenderer].book.tenders["o1"].assigned
        for cmd in driver.commands[before:]:
            holder = assigned.get(cmd.job_id)
            assert holder == victim, f"{victim} started {cmd.job_id}, held by {holder}"
        before = len(driver.commands)


def test_peers_whose_views_flapped_as_the_link_healed_all_follow_the_highest_stated_epoch():
    """partition-tenderer seed 3001: as the link healed, a contractor lost the successor for a
    moment and re-elected the order's tenderer over what it saw, a robot that never tendered
    it.  A state at the same epoch as the one it had heard then lost the tie to that guess, so
    it refused the successor's states and cancels from then on and kept a job the successor
    had re-awarded.  Here the flap leaves one contractor alone with the old tenderer (it takes
    the order over) and the others re-electing when it re-opens its session: authority follows
    the highest epoch stated, a tie between two stated claims is broken between those two, and
    an election only fills in where no claim was heard."""
    rig = Rig(robots={"r1": (0.0, 0.0), "r2": (10.0, 0.0), "r3": (5.0, 8.0), "r4": (2.0, 9.0), "r5": (8.0, 6.0)})
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    rig.net.partition({rig.agents[tenderer].bus.name})
    for _ in range(int(10 / 0.05)):  # both sides go on on their own
        rig.sweep()
    (successor,) = [r for r in one_tenderer(rig, "o1") if r != tenderer]
    assert rig.agents[successor].book.tenders["o1"].epoch == 1
    contractor = max((r for r in rig.agents if r not in (tenderer, successor)),
                     key=lambda r: len(rig.agents[r].bidder.held))
    rig.net.partition({rig.agents[tenderer].bus.name, rig.agents[contractor].bus.name})  # the heal flaps
    for _ in range(int(3 / 0.05)):
        rig.sweep()
    rig.net.heal()
    orders, rig.orders = rig.orders, []

    def one_believed_tenderer() -> bool:
        tenderers = one_tenderer(rig, "o1")
        return len(tenderers) == 1 and all(a.book.claimed_by.get("o1") == tenderers[0] for a in rig.agents.values())

    rig.run_until(lambda: one_believed_tenderer()
                  and all(len(h) == 1 for h in rig.holders("o1").values()) and len(rig.holders("o1")) == 6,
                  max_s=20 * AUDIT_EVERY_S)
    rig.orders = orders


def test_a_link_dead_on_one_side_only_is_found_by_the_peer_that_kept_it_and_dialled_again():
    """partition-half seeds 5000 and 5004: after the healed split the tenderer's session closed
    its link to a contractor and saw it go, while the contractor's session kept the link and
    the tenderer's token.  Nothing crossed it: the tenderer re-awarded the contractor's jobs,
    its audits ignored the contractor (not live to it) and its states never reached it, so
    the contractor kept its doubles for good.  The contractor finds that the tenderer has
    stopped announcing itself and does not answer a direct query; it opens its session again."""
    rig = Rig()
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    victim = max((r for r in rig.agents if r != tenderer), key=lambda r: len(rig.agents[r].bidder.held))
    kept = sorted(h.job.job_id for h in rig.agents[victim].bidder.held)
    assert kept
    t_bus, v_bus = rig.agents[tenderer].bus.name, rig.agents[victim].bus.name
    rig.net.sever(t_bus, v_bus, noticed_by={t_bus})
    rig.run_until(lambda: all(any(r != victim for r in rig.holders("o1")[j]) for j in kept), max_s=30)
    assert all(len(rig.holders("o1")[j]) == 2 for j in kept)  # re-awarded, and still on the victim's list
    orders, rig.orders = rig.orders, []
    rig.run_until(lambda: all(len(h) == 1 for h in rig.holders("o1").values()) and len(rig.holders("o1")) == 6
                  and victim in rig.agents[tenderer].members.live, max_s=20 * AUDIT_EVERY_S)
    rig.orders = orders
    assert rig.agents[victim].bus.reopened == 1


def test_a_robot_whose_own_announcements_are_lost_never_takes_itself_for_a_mute_peer():
    """CI, test_drop_20_percent seed 0 (and a local repro, seed 7): under 20 % loss three of a
    robot's own announcements in a row were lost on the way to its own subscriber; it probed
    itself, a robot ignores its own answer to a contracts query, so it logged MUTE about itself
    and opened its session again, twice: its peers took its order over and the plan never
    settled in 90 s.  A robot's own silence is no dead link: only peers are probed."""
    rig = Rig()
    rig.allocate_six()
    robot = sorted(rig.agents)[0]
    rig.agents[robot].bus.drop = 1.0  # everything it says is lost: to the others and to itself
    until = rig.clock() + 10 * MUTE_ANNOUNCES * rig.cfg.timing.announce_s
    rig.run_until(lambda: rig.clock() >= until, max_s=60)
    assert rig.agents[robot].bus.reopened == 0
