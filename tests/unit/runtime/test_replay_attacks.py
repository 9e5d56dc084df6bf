"""Attacks on the replay protection, through an agent (protocol/replay.py, runtime/intake.py).

Each was a finding: invented senders evicting the real ones from the bounded table (5), one
message numbered 2^63-1 making every later one of its sender "old" (6), and two processes
submitting as one client, where the later one's clock put the earlier one below the window
(8).  All on the FakeNetwork; sequence numbers from real Sequencers (the wall clock).
"""

from __future__ import annotations

import time

from tendernet.agent.roles.election import tenderer_of
from tendernet.agent.runtime.agent import Agent
from tendernet.protocol import keys
from tendernet.protocol.messages import Award, Cancel, Capabilities, JobSpec, Msg, Order, encode
from tendernet.protocol.replay import Sequencer
from tests.fakes import FakeBus
from tests.unit.runtime.test_agent_loop import FLEET

JOB = JobSpec(job_id="j", at=(1.0, 1.0))


def _tendered_by(agent: Agent, robot: str) -> str:
    return next(o for o in (f"o{k}" for k in range(200)) if tenderer_of(o, agent.members.live) == robot)


def _put(bus: FakeBus, agent: Agent, msg: Msg, key: str | None = None) -> None:
    bus.put(key or keys.inbox(FLEET, msg.sender, agent.me.id), encode(msg))
    _settle(agent)


def _settle(agent: Agent) -> None:
    bus = agent.bus
    assert isinstance(bus, FakeBus)
    while not bus.events.empty():
        agent.step(0)


class _Process:
    """One sending process: ids ``<name>.<boot>.<n>`` and numbers from its Sequencer."""

    def __init__(self, name: str, boot: str, start_ns: int | None = None) -> None:
        self.name, self.boot, self.n = name, boot, 0
        self.sequencer = Sequencer(start_ns)

    def head(self) -> dict[str, str]:
        self.n += 1
        return {"sender": self.name, "msg_id": f"{self.name}.{self.boot}.{self.n}"}

    def stamp(self, msg: Msg) -> Msg:
        return self.sequencer.stamp(msg)


def test_invented_senders_do_not_push_a_robot_out_of_the_replay_table(lone):
    """Finding 5: 5,000 messages from invented names evicted r2's window from the bounded
    table (4,096 senders); a recorded Cancel of r2 played back afterwards was new again and
    cancelled the contract r2 had awarded since."""
    agent, peers, _ = lone
    order_id = _tendered_by(agent, "r2")
    r2 = _Process("r2", "123456789")
    _put(peers["r2"], agent, r2.stamp(Award(**r2.head(), order_id=order_id, round=1, robot="r1", job=JOB)))
    cancel = r2.stamp(Cancel(**r2.head(), order_id=order_id, job_id="j", robot="r1"))
    _put(peers["r2"], agent, cancel)
    _put(peers["r2"], agent, r2.stamp(Award(**r2.head(), order_id=order_id, round=2, robot="r1", job=JOB)))
    assert agent.bidder.holds(order_id, "j")
    flood = Sequencer()
    for k in range(5000):  # announcements of robots nobody has heard of, on keys anyone may use
        name = f"ghost{k}"
        caps = Capabilities(sender=name, msg_id=f"{name}.1.0", robot=name, capabilities={}, speed=1.0,
                            position=(0.0, 0.0))
        peers["r3"].put(keys.caps(FLEET, name), encode(flood.stamp(caps)))
    _settle(agent)
    dropped = agent.intake.replays.dropped
    _put(peers["r2"], agent, cancel)  # the recorded cancel, played back
    assert agent.bidder.holds(order_id, "j"), "a replay after the flood was accepted"
    assert agent.intake.replays.dropped == dropped + 1


def test_one_message_numbered_far_ahead_does_not_silence_its_sender(lone):
    """Finding 6: a message under r2's key numbered 2^63-1 made every later message of r2
    older than the window, until r2 restarted.  Numbers are wall-clock nanoseconds plus a
    count, so one beyond the receiver's clock plus the skew allowance is refused unrecorded."""
    agent, peers, _ = lone
    order_id = _tendered_by(agent, "r2")
    r2 = _Process("r2", "123456789")
    refused = agent.intake.refusals.total
    poison = Sequencer(2**63 - 2).stamp(Cancel(**r2.head(), order_id=order_id, job_id="x", robot="r1"))
    assert poison.seq == 2**63 - 1
    _put(peers["r2"], agent, poison)  # under r2's key, with r2's process in its id
    _put(peers["r2"], agent, r2.stamp(Award(**r2.head(), order_id=order_id, round=1, robot="r1", job=JOB)))
    assert agent.bidder.holds(order_id, "j"), "r2's award after the poisoned number was dropped as old"
    assert agent.intake.replays.ahead == 1 and agent.intake.refusals.total == refused + 1


def test_a_number_within_the_skew_allowance_is_still_accepted(lone):
    agent, peers, _ = lone
    order_id = _tendered_by(agent, "r2")
    r2 = _Process("r2", "123456789", start_ns=time.time_ns() + 60 * 10**9)  # its clock a minute ahead
    _put(peers["r2"], agent, r2.stamp(Award(**r2.head(), order_id=order_id, round=1, robot="r1", job=JOB)))
    assert agent.bidder.holds(order_id, "j") and agent.intake.replays.ahead == 0


def test_two_processes_submitting_as_one_client_are_both_heard(lone):
    """Finding 8: two ``tendernet order`` processes as client ``feeder``: the later one
    numbered from its later clock, the earlier one's orders fell below the window and were
    dropped as old, and its wave was never tendered.  Windows are per (sender, process)."""
    agent, peers, _ = lone
    now = time.time_ns()
    first, second = _Process("feeder", "4242", now - 10**9), _Process("feeder", "4343", now)

    def order(proc: _Process, order_id: str) -> Order:
        msg = proc.stamp(Order(**proc.head(), order_id=order_id, jobs=[JOB]))
        assert isinstance(msg, Order)
        return msg

    _put(peers["r2"], agent, order(second, "later"), keys.order(FLEET, "feeder", "later"))
    earlier = order(first, "earlier")
    _put(peers["r2"], agent, earlier, keys.order(FLEET, "feeder", "earlier"))
    assert agent.book.knows("later")
    assert agent.book.knows("earlier"), "the earlier process's order was dropped as older than the window"
    dropped = agent.intake.replays.dropped
    _put(peers["r2"], agent, earlier, keys.order(FLEET, "feeder", "earlier"))  # a replay keeps its msg_id
    assert agent.intake.replays.dropped == dropped + 1
