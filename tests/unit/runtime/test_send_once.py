"""A message to many receivers (a call for bids) is stamped and encoded once; the round's
winner prices the next pool right after it confirms (issue 10: award latency)."""

from __future__ import annotations

from tendernet.agent.roles.send import Send
from tendernet.protocol import keys
from tendernet.protocol.messages import Award, CallForBids, JobSpec, decode, encode
from tests.unit.runtime.test_agent_loop import FLEET, foreign_order


def test_a_call_for_bids_to_three_bidders_is_one_payload_with_one_sequence_number(lone):
    agent, _peers, _clock = lone
    cfp = CallForBids(sender="r1", msg_id=agent.next_id(), order_id="o", round=1, tenderer="r1",
                      pool=[JobSpec(job_id="j", at=(1.0, 1.0))])
    before = len(agent.bus.puts)
    agent._send([Send("inbox", r, cfp) for r in ("r1", "r2", "r3")])
    sent = agent.bus.puts[before:]
    assert [k for k, _ in sent] == [keys.inbox(FLEET, "r1", r) for r in ("r1", "r2", "r3")]
    assert len({p for _, p in sent}) == 1
    seq = decode(sent[0][1]).seq
    agent._send([Send("inbox", "r2", cfp)])  # a later send of it is a new message
    assert decode(agent.bus.puts[-1][1]).seq > seq


def test_the_winner_prefetches_after_its_confirmation_is_sent(lone, monkeypatch):
    agent, peers, _clock = lone
    order_id = foreign_order(agent)
    tenderer = agent.authority.rightful(order_id)
    seen: list[tuple[str, int]] = []
    real = agent.bidder.prefetch
    monkeypatch.setattr(agent.bidder, "prefetch", lambda o: seen.append((o, len(agent.bus.puts))) or real(o))
    job = JobSpec(job_id="j1", at=(1.0, 1.0))
    award = Award(sender=tenderer, msg_id="a", order_id=order_id, round=1, robot="r1", job=job, seq=1)
    peers[tenderer].put(keys.inbox(FLEET, tenderer, "r1"), encode(award))
    before = len(agent.bus.puts)
    agent.step(0)
    assert seen and seen[0][0] == order_id
    kinds = [type(decode(p)).__name__ for _, p in agent.bus.puts[before:seen[0][1]]]
    assert "Confirm" in kinds  # the confirmation went out before the pricing began
