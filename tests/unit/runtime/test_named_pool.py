"""Calls for bids name the pool's jobs (issue 10): every peer holds the order, so a call
carries job ids, not 200 job specs each round; a bidder that lacks the order says so
and is sent the pool in full."""

from __future__ import annotations

from tendernet.agent.roles.election import tenderer_of
from tendernet.protocol import keys
from tendernet.protocol.messages import CallForBids, NoBid, decode, encode
from tests.unit.runtime.test_agent_loop import FLEET, Rig, six_jobs


def calls_sent(rig: Rig, robot: str) -> list[tuple[str, CallForBids]]:
    out = []
    for key, payload in rig.agents[robot].bus.puts:
        msg = decode(payload)
        if isinstance(msg, CallForBids):
            out.append((key.rsplit("/", 1)[-1], msg))
    return out


def test_a_call_for_bids_names_the_jobs_of_the_order_every_peer_holds():
    rig = Rig()
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    calls = calls_sent(rig, tenderer)
    assert calls and all(not m.pool and m.pool_ids for _, m in calls)
    first = calls[0][1]
    assert sorted(first.pool_ids) == sorted(j.job_id for j in six_jobs().jobs)
    assert len(rig.holders("o1")) == 6


def test_a_bidder_that_lacks_the_order_is_sent_the_pool_in_full_and_still_wins_its_jobs(monkeypatch):
    rig = Rig()
    tenderer = tenderer_of("o1", rig.agents)
    lacking = next(r for r in sorted(rig.agents) if r != tenderer)
    monkeypatch.setattr(rig.agents[lacking], "_on_order", lambda order, now: None)  # it never keeps the order
    rig.allocate_six()
    assert "o1" not in rig.agents[lacking].book.orders
    asked = [decode(p) for k, p in rig.agents[lacking].bus.puts if isinstance(decode(p), NoBid)
             and decode(p).needs_jobs]
    assert asked, "it never said it lacks the order"
    to_it = [m for target, m in calls_sent(rig, tenderer) if target == lacking]
    assert any(m.pool and not m.pool_ids for m in to_it)  # then the pool in full
    assert all(m.pool for m in to_it[to_it.index(next(m for m in to_it if m.pool)):])  # from then on
    assert any(h[0] == lacking for h in rig.holders("o1").values()), "the nearest robot won nothing"


def test_a_call_naming_jobs_the_order_does_not_have_is_refused():
    rig = Rig()
    rig.allocate_six()
    tenderer = tenderer_of("o1", rig.live)
    victim = next(r for r in sorted(rig.agents) if r != tenderer)
    forged = CallForBids(sender=tenderer, msg_id=f"{tenderer}.x.1", order_id="o1", round=99, tenderer=tenderer,
                         pool_ids=["j0", "not-in-the-order"])
    before = rig.agents[victim].intake.refusals.total
    rig.agents[tenderer].bus.put(keys.inbox(FLEET, tenderer, victim),
                                 encode(rig.agents[tenderer].sequencer.stamp(forged)))
    rig.agents[victim].step(0)
    assert rig.agents[victim].intake.refusals.total == before + 1
    assert rig.agents[victim].authority.refusal(forged, []) == "calls for bids on jobs that are not in the order"
