"""Keys name their sender (issue 9, item 2): a payload claiming another sender than its key
is refused; replays and duplicates change nothing; an agent that reaches no peer says so
and tenders nothing alone.  All on the FakeNetwork, time from a FakeClock."""

from __future__ import annotations

import logging

import msgspec
import pytest

from tendernet.agent.roles.election import tenderer_of
from tendernet.agent.runtime.agent import Agent
from tendernet.agent.runtime.membership import ISOLATION_WARN_S
from tendernet.protocol import keys
from tendernet.protocol.messages import (
    Award,
    Cancel,
    Capabilities,
    Contracts,
    JobSpec,
    NoBid,
    Order,
    OrderState,
    decode,
    encode,
)
from tendernet.protocol.replay import WINDOW, ReplayWindow, Sequencer
from tests.fakes import FakeClock, FakeNetwork
from tests.unit.runtime.test_agent_loop import FLEET, Rig, drain, fleet_config, foreign_order, send, six_jobs

JOB = JobSpec(job_id="j", at=(1.0, 1.0))


def _tendered_by(agent: Agent, robot: str) -> str:
    return next(o for o in (f"o{k}" for k in range(200)) if tenderer_of(o, agent.members.live) == robot)


# --- the key names the sender -----------------------------------------------------------------


def test_a_message_claiming_another_sender_than_its_key_is_refused(lone):
    """Before keys named senders, r3 could put an OrderState naming r2 (its order's tenderer)
    on a shared key and drop r1's job; now the key says r3 spoke, whatever the payload says."""
    agent, peers, _ = lone
    order_id = _tendered_by(agent, "r2")
    h = {"sender": "r2", "msg_id": "m"}
    send(peers["r2"], agent, Award(**h, order_id=order_id, round=1, robot="r1", job=JOB))
    assert agent.bidder.holds(order_id, "j")
    forged = OrderState(**h, order_id=order_id, tenderer="r2", assigned={}, pool=["j"], settled=True)
    send(peers["r3"], agent, forged, keys.news(FLEET, "r3", order_id))  # r3's key, r2's name
    send(peers["r3"], agent, Cancel(**h, order_id=order_id, job_id="j", robot="r1"), keys.inbox(FLEET, "r3", "r1"))
    assert agent.bidder.holds(order_id, "j")
    assert agent.intake.refusals.total == 2
    assert {k for k, _kind in agent.intake.refusals.counts} == {keys.news(FLEET, "r3", order_id),
                                                          keys.inbox(FLEET, "r3", "r1")}
    # the rightful tenderer, on its own key, still can
    send(peers["r2"], agent, Cancel(**h, order_id=order_id, job_id="j", robot="r1"))
    assert not agent.bidder.holds(order_id, "j")


def test_a_forged_capability_announcement_on_another_robot_s_key_is_refused(lone):
    agent, peers, _ = lone
    before = agent.members.caps.get("r2")
    ghost = Capabilities(sender="r3", msg_id="c", robot="r3", capabilities={}, speed=1.0, position=(0.0, 0.0))
    send(peers["r3"], agent, ghost, keys.caps(FLEET, "r2"))
    assert agent.members.caps.get("r2") == before and "r3" not in agent.members.caps
    assert agent.intake.refusals.total == 1


def test_a_contracts_answer_for_another_robot_is_not_believed(lone):
    agent, peers, _ = lone
    lie = Contracts(sender="r2", msg_id="x", robot="r2", contracts=[])
    peers["r3"].serve(keys.contracts(FLEET, "r3"), lambda: encode(lie))  # r3 answers as r2
    peers["r2"].serve(keys.contracts(FLEET, "r2"), lambda: encode(Contracts(sender="r2", msg_id="y", robot="r2",
                                                                              contracts=[])))
    order_id = "o1"
    agent._start_query("improve", order_id, agent.clock())
    q = next(iter(agent.queries.in_flight.values()))
    agent.step(0)
    assert "r3" not in q.replies and agent.intake.refusals.total == 1


# --- replays and duplicates -------------------------------------------------------------------


def test_the_replay_window_drops_duplicates_and_old_numbers_and_tolerates_reordering():
    w = ReplayWindow(window=8)
    assert [w.accept("a", s) for s in (100, 102, 101, 102, 100)] == [True, True, True, False, False]
    assert w.accept("a", 200) and not w.accept("a", 150)  # more than the window below the highest
    assert w.accept("a", 195) and not w.accept("a", 195)  # inside the window, once
    assert w.accept("b", 1) and w.accept("a", 0) and w.accept("a", 0)  # per sender; unstamped passes
    assert w.dropped == 4


def test_a_sender_restarted_with_a_clock_gone_back_is_readmitted_once_it_rejoined():
    w = ReplayWindow(window=8)
    assert w.accept("a", 1000) and w.accept("a", 1001)
    assert not w.accept("a", 10)  # looks like an old message ...
    w.restarted("a")  # ... until its liveliness token came back: a new life
    assert not w.accept("a", 1001)  # a replay of the old life is still a duplicate
    assert w.accept("a", 10) and w.accept("a", 11) and not w.accept("a", 10)


def test_the_window_stays_bounded():
    w = ReplayWindow(window=16, max_senders=10)
    for s in range(1, 5000):
        w.accept("a", s)
    for k in range(50):
        w.accept(f"s{k}", 1)
    assert len(w._seen) == 10 and w._seen.get("a", w._seen["s49"]).mask.bit_length() <= 16


def test_a_window_is_a_bitmap_of_its_numbers_whatever_they_are():
    """A set of every number in the window grew to about half a megabyte per sender in a
    long shift (4096 numbers of 28 bytes plus the table); a bitmap of 4096 bits is 512 bytes."""
    import sys

    w = ReplayWindow()
    for s in range(10**15, 10**15 + 3 * WINDOW):
        assert w.accept("a", s)
    assert sys.getsizeof(w._seen["a"].mask) <= WINDOW // 8 + 64
    assert not w.accept("a", 10**15 + 3 * WINDOW - 5) and w.accept("a", 10**18)  # a new life far above
    assert sys.getsizeof(w._seen["a"].mask) <= 64 and not w.accept("a", 10**18)


def test_sequencers_number_upwards_and_a_new_life_continues_above_the_old():
    first = Sequencer()
    a, b = (first.stamp(Cancel(sender="r", msg_id=str(k), order_id="o", job_id="j", robot="r")) for k in "ab")
    assert 0 < a.seq < b.seq
    later = Sequencer().stamp(a)
    assert later.seq > b.seq
    assert WINDOW >= 1024  # reordering tolerance: far more than one round's messages per sender


def test_a_replayed_cancel_after_the_job_was_awarded_again_changes_nothing(lone):
    """A recorded cancel played back once the tenderer awarded the job to this robot again
    used to cancel the new contract (a Cancel names only the order, job and robot)."""
    agent, peers, _ = lone
    order_id = _tendered_by(agent, "r2")
    tenderer = Sequencer()
    h = {"sender": "r2", "msg_id": "m"}

    def put(msg, key=None):
        peers["r2"].put(key or keys.inbox(FLEET, "r2", "r1"), encode(msg))
        agent.step(0)

    put(tenderer.stamp(Award(**h, order_id=order_id, round=1, robot="r1", job=JOB)))
    cancel = tenderer.stamp(Cancel(**h, order_id=order_id, job_id="j", robot="r1"))
    put(cancel)
    assert not agent.bidder.holds(order_id, "j")
    put(tenderer.stamp(Award(**h, order_id=order_id, round=2, robot="r1", job=JOB)))
    assert agent.bidder.holds(order_id, "j")
    put(cancel)  # the replay
    put(cancel)
    assert agent.bidder.holds(order_id, "j") and agent.intake.replays.dropped == 2


def test_what_an_agent_sends_is_stamped_in_increasing_order(lone):
    agent, peers, clock = lone
    drain(peers["r2"])
    send(peers["r2"], agent, Award(sender="r2", msg_id="m", order_id=_tendered_by(agent, "r2"), round=1,
                                   robot="r1", job=JOB))
    clock.advance(60.0)
    agent.step(0)  # an announcement too
    seqs = [decode(p).seq for _k, p in agent.bus.puts]
    assert seqs and all(s > 0 for s in seqs) and seqs == sorted(seqs) and len(set(seqs)) == len(seqs)


# --- an agent that reaches nobody says so ------------------------------------------------------


def test_an_agent_that_reaches_no_configured_peer_says_so_and_tenders_nothing_alone(caplog):
    """Split brain, as the CN-only certificates produced it: each agent alone, each tendering
    the order itself.  Now the lone agent holds the order back, says ISOLATED in its log and
    in its contracts answer, and tenders it once a peer appears."""
    clock = FakeClock(100.0)
    net = FakeNetwork()
    agent = Agent(fleet_config(), "r1", clock=clock)
    agent.open(bus=net.bus("r1"))
    feeder = net.bus("feeder")
    order = six_jobs("o1")
    with caplog.at_level(logging.INFO, "tendernet.agent"):
        for _ in range(int(ISOLATION_WARN_S / 0.5) + 4):
            feeder.put(keys.order(FLEET, "feeder", "o1"), encode(order))
            agent.step(0)
            clock.advance(0.5)
    assert agent.members.isolated and not agent.book.tenders
    assert any("ISOLATED" in r.getMessage() and r.levelno == logging.ERROR for r in caplog.records)
    assert decode(agent.answer.data).isolated
    assert not [p for k, p in agent.bus.puts if "/to/" in k]  # no call for bids went out
    peer = net.bus("r2")
    peer.declare_token(keys.alive(FLEET, "r2"))
    agent.step(0)
    assert not agent.members.isolated and "o1" in agent.book.claimed_by
    assert ("o1" in agent.book.tenders) == (tenderer_of("o1", {"r1", "r2"}) == "r1")


def test_a_fleet_of_one_is_not_isolated():
    clock = FakeClock(100.0)
    agent = Agent(fleet_config({"r1": (0.0, 0.0)}), "r1", clock=clock)
    agent.open(bus=FakeNetwork().bus("r1"))
    for _ in range(30):
        agent.step(0)
        clock.advance(1.0)
    assert not agent.members.isolated


def test_a_robot_whose_peers_died_later_goes_on_alone():
    rig = Rig()
    rig.allocate_six()
    rig.kill("r2")
    rig.kill("r3")
    for _ in range(int(ISOLATION_WARN_S / 0.05) + 20):
        rig.sweep()
    assert not rig.agents["r1"].members.isolated
    rig.submit(six_jobs("o2"))
    rig.run_until(lambda: rig.allocated_once("o2"), max_s=60)


@pytest.mark.parametrize("field", ["refused", "bad_in"])
def test_the_contracts_answer_carries_the_refusal_and_bad_message_counts(lone, field):
    agent, peers, _ = lone
    if field == "refused":
        send(peers["r3"], agent, Cancel(sender="r2", msg_id="m", order_id="o", job_id="j", robot="r1"),
             keys.inbox(FLEET, "r3", "r1"))
    else:
        peers["r3"].put(keys.inbox(FLEET, "r3", "r1"), b"\xc1")
    agent.step(0)
    answer = msgspec.msgpack.decode(agent.answer.data)
    assert answer[field] == {keys.inbox(FLEET, "r3", "r1"): 1}


# --- floods from one sender ---------------------------------------------------------------------


def test_token_buckets_refill_at_their_rate_and_stay_bounded():
    from tendernet.agent.runtime.limits import TokenBuckets

    b = TokenBuckets(rate=2.0, burst=3.0, max_senders=4)
    assert [b.allow("a", 0.0) for _ in range(4)] == [True, True, True, False]
    assert b.allow("a", 0.5) and not b.allow("a", 0.5)  # one token back after 0.5 s at 2/s
    for k in range(10):
        b.allow(f"s{k}", 1.0)
    assert len(b._buckets) == 4 and b.limited == 2


def test_a_message_on_a_robot_only_key_from_a_sender_with_no_token_is_dropped_undecoded(lone, monkeypatch):
    import tendernet.agent.runtime.intake as agent_module

    agent, peers, _ = lone
    decoded = []
    real = agent_module.decode
    monkeypatch.setattr(agent_module, "decode", lambda p: decoded.append(p) or real(p))
    rogue = peers["r2"]  # any session can put under any key without an ACL
    for k in ("to/r1", "news/o"):
        rogue.put(f"tn/{FLEET}/from/rogue/{k}", b"\x80" * 10_000)
    agent.step(0)
    assert b"\x80" * 10_000 not in decoded and agent.intake.refusals.total == 2


def test_a_storm_of_calls_for_bids_on_invented_orders_is_priced_a_few_times_then_dropped_undecoded(lone, monkeypatch):
    """A live peer elected (over the others) for invented order ids used to make every
    robot price each of its calls: one priced bid pool per order id ever seen."""
    import tendernet.agent.runtime.intake as agent_module
    from tendernet.protocol.messages import CallForBids

    agent, peers, clock = lone
    priced, decoded = [], []
    monkeypatch.setattr(agent.bidder, "on_cfp", lambda cfp, *_: priced.append(cfp.order_id) or
                        NoBid(sender="r1", msg_id="x", order_id=cfp.order_id, round=cfp.round, robot="r1"))
    real = agent_module.decode
    monkeypatch.setattr(agent_module, "decode", lambda p: decoded.append(p) or real(p))
    invented = [o for o in (f"x{k}" for k in range(400)) if tenderer_of(o, agent.members.live - {"r1"}) == "r2"][:100]
    for k, order_id in enumerate(invented):
        send(peers["r2"], agent, CallForBids(sender="r2", msg_id=f"c{k}", order_id=order_id, round=1,
                                             tenderer="r2", pool=[JOB]))
    assert len(priced) == 5  # the burst; the rest dropped before their pool is decoded, counted
    assert agent.intake.unknown_cfp_limit.limited == len(invented) - 5
    assert agent.intake.refusals.total == len(invented) - 5
    assert sum(1 for p in decoded if b"cfp" in p) == 5
    clock.advance(10.0)  # the bucket refills: a lost Order's calls are still answered
    send(peers["r2"], agent, CallForBids(sender="r2", msg_id="c-late", order_id=invented[0], round=2,
                                         tenderer="r2", pool=[JOB]))
    assert len(priced) == 6
    send(peers["r2"], agent, six_jobs("known"), keys.order(FLEET, "feeder", "known"))
    for k in range(20):  # calls on an order this robot received are never limited
        send(peers["r2"], agent, CallForBids(sender="r2", msg_id=f"k{k}", order_id="known", round=k + 1,
                                             tenderer="r2", pool=[six_jobs("known").jobs[0]]))
    assert priced.count("known") == (20 if tenderer_of("known", agent.members.live) == "r2" else 0)


def test_calls_for_bids_on_jobs_that_are_not_in_the_order_are_refused(lone, monkeypatch):
    agent, peers, _ = lone
    order_id = _tendered_by(agent, "r2")
    send(peers["r2"], agent, six_jobs(order_id), keys.order(FLEET, "feeder", order_id))
    from tendernet.protocol.messages import CallForBids

    invented = JobSpec(job_id="not-in-the-order", at=(3.0, 3.0))
    send(peers["r2"], agent, CallForBids(sender="r2", msg_id="c", order_id=order_id, round=1, tenderer="r2",
                                         pool=[six_jobs(order_id).jobs[0], invented]))
    assert agent.intake.refusals.total == 1 and not agent.bidder._pools.get(order_id)


def test_a_flood_of_orders_from_one_submitter_is_rate_limited_and_a_real_order_still_allocates():
    from tendernet.agent.runtime.intake import ORDER_BURST

    rig = Rig()
    for _ in range(5):
        rig.sweep()
    flood = rig.net.bus("flooder")
    for k in range(int(ORDER_BURST) + 200):
        flood.put(keys.order(FLEET, "flooder", f"f{k}"), encode(Order(sender="flooder", msg_id=f"m{k}",
                                                                        order_id=f"f{k}", jobs=[])))
    for _ in range(3):  # a step handles a bounded batch of events
        rig.sweep(0.001)
    for agent in rig.agents.values():
        # the burst, and what the rate refilled over the sweeps' few milliseconds of fake time
        assert ORDER_BURST <= len(agent.book.orders) <= ORDER_BURST + 2 and agent.intake.order_limit.limited >= 198
    rig.submit(six_jobs("real"))  # another submitter: its own bucket
    rig.run_until(lambda: rig.allocated_once("real"), max_s=60)


def test_a_result_for_a_job_another_robot_holds_is_refused_and_the_job_stays_with_its_holder():
    """A live robot reporting 'completed' for a job it never held used to take it from its
    holder (cancelled there) and mark it done, so it was never executed."""
    from tendernet.protocol.messages import Result

    rig = Rig()
    rig.allocate_six()
    holders = rig.holders("o1")
    job, (holder,) = next((j, h) for j, h in sorted(holders.items()))
    liar = next(r for r in sorted(rig.agents) if r != holder)
    tenderer = tenderer_of("o1", rig.live)
    lie = Result(sender=liar, msg_id="lie", robot=liar, order_id="o1", job_id=job, completed=True)
    rig.agents[liar].bus.put(keys.inbox(FLEET, liar, tenderer), encode(Sequencer().stamp(lie)))
    for _ in range(40):
        rig.sweep()
    tender = rig.agents[tenderer].book.tenders["o1"]
    assert job not in tender.completed and tender.assigned[job] == holder
    assert rig.holders("o1")[job] == [holder]
    assert rig.agents[tenderer].intake.refusals.total >= 1
    # the holder's own result counts
    truth = Result(sender=holder, msg_id="ok", robot=holder, order_id="o1", job_id=job, completed=True)
    rig.agents[holder].bus.put(keys.inbox(FLEET, holder, tenderer), encode(Sequencer().stamp(truth)))
    rig.sweep()
    assert job in tender.completed


# --- one robot id, one agent --------------------------------------------------------------------


def test_a_second_agent_with_a_live_robot_id_is_refused_at_start():
    """Two agents with the same id used to both accept and journal the same jobs."""
    from tendernet.agent.runtime.agent import DuplicateIdentity

    net = FakeNetwork()
    first = Agent(fleet_config(), "r1", clock=FakeClock(100.0))
    first.open(bus=net.bus("r1-a"))
    second = Agent(fleet_config(), "r1", clock=FakeClock(100.0))
    with pytest.raises(DuplicateIdentity, match="robot r1 is already live in fleet f"):
        second.open(bus=net.bus("r1-b"))


@pytest.mark.faults("namesake")  # the earlier one counts its later namesake (status shows it until it stops)
def test_namesakes_that_missed_each_other_at_start_settle_it_the_later_one_stops():
    """Started at the same moment (neither saw the other's token yet): the announcements
    tell them apart, and the one that started later ends."""
    import itertools as it

    from tendernet.agent.runtime.agent import DuplicateIdentity

    net = FakeNetwork()
    clock = FakeClock(100.0)
    older, newer = Agent(fleet_config(), "r1", clock=clock), Agent(fleet_config(), "r1", clock=clock)
    assert older._seq_start < newer._seq_start
    newer._id_prefix = "r1.other."  # two processes: different boots
    newer.next_id = (lambda c: lambda: f"r1.other.{next(c)}")(it.count())
    older.open(bus=net.bus("a"))
    bus_b = net.bus("b")
    bus_b.live_tokens = lambda pattern, timeout_s=1.0: []  # it missed the token at start
    newer.open(bus=bus_b)
    for _ in range(3):
        older.step(0)
        newer.step(0)
        clock.advance(3.0)  # announcements every 2 s
    assert newer.duplicate_of is not None and older.duplicate_of is None
    stop = type("S", (), {"is_set": lambda self: False})()
    newer.open = lambda *a, **k: None  # already open: run() only loops
    with pytest.raises(DuplicateIdentity, match="this second agent stops"):
        newer.run(stop, max_s=5)


def test_the_bid_pools_a_bidder_keeps_are_bounded():
    """Issue 8: one priced bid pool per order id ever seen grew an agent to 1.1 GiB."""
    from tendernet.agent.roles.bidder import MAX_POOLS
    from tendernet.protocol.messages import CallForBids

    rig = Rig()
    bidder = rig.agents["r1"].bidder
    for k in range(3 * MAX_POOLS):
        bidder.on_cfp(CallForBids(sender="t", msg_id=f"c{k}", order_id=f"o{k}", round=1, tenderer="t",
                                  pool=[JOB]))
    assert len(bidder._pools) == MAX_POOLS and f"o{3 * MAX_POOLS - 1}" in bidder._pools


@pytest.mark.faults("handler.Cancel")
def test_a_guarded_step_s_fault_is_counted_in_the_contracts_answer_and_shown_by_status(lone, monkeypatch):
    from rich.console import Console

    from tendernet.agent.cli.fleet import status_table

    agent, peers, _ = lone

    def broken(msg):
        raise RuntimeError("a bug in the bidder")

    monkeypatch.setattr(agent.bidder, "on_cancel", broken)
    order_id = foreign_order(agent)
    tenderer = agent.authority.rightful(order_id)
    send(peers[tenderer], agent, Cancel(sender=tenderer, msg_id="m", order_id=order_id, job_id="j", robot="r1"))
    agent.step(0)
    answer = decode(agent.answer.data)
    assert answer.faults == {"handler.Cancel": 1}
    console = Console(width=200, record=True)
    console.print(status_table(agent.fleet, {"r1": answer}))
    assert "handler.Cancel=1" in console.export_text()
