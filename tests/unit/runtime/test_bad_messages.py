"""Issue 9: hostile messages on every key kill no agent; bad-message logging is keyed on the key.

On the FakeNetwork (no Zenoh, fake time): the deep-nesting message and a few other
shapes are published on every key an agent subscribes to, and answered to its
contracts queries; the fleet then still allocates.  10^4 bad messages with 10^4 forged
senders write a handful of warning lines, not 9,984.
"""

from __future__ import annotations

import logging

import msgspec

from tendernet.protocol import keys
from tendernet.protocol.badlog import MAX_TRACKED, WARN_CAP_PER_WINDOW, WINDOW_S, BadMessages
from tendernet.protocol.bus import BusEvent
from tendernet.protocol.messages import Contracts, decode
from tests.unit.runtime.test_agent_loop import FLEET, Rig, six_jobs

HOSTILE = [b"\x91" * 1000 + b"\xc0", b"\x81\xa1a" * 1000 + b"\xc0", b"\x91" * 100_000, b"\xdd\xff\xff\xff\xff",
           b"\xc1", b""]


def every_key(robot: str) -> list[str]:
    # the attacker's own keys, and a live robot's (without an ACL anyone may put there)
    return [keys.inbox(FLEET, "attacker", robot), keys.order(FLEET, "attacker", "o1"),
            keys.news(FLEET, "attacker", "o1"), keys.caps(FLEET, "r9"),
            keys.inbox(FLEET, "r2", robot), keys.news(FLEET, "r2", "o1")]


def test_hostile_payloads_on_every_key_kill_nothing_and_the_fleet_still_allocates():
    rig = Rig()
    attacker = rig.net.bus("attacker")
    for payload in HOSTILE:
        for robot in rig.agents:
            for key in every_key(robot):
                attacker.put(key, payload)
    for agent in rig.agents.values():  # and as answers to a contracts query
        for payload in HOSTILE:
            agent.bus.events.put(BusEvent("reply", keys.contracts(FLEET, "r9"), payload, tag="x"))
    rig.sweep()
    for agent in rig.agents.values():
        # undecodable where decoded; on a non-live sender's robot-only keys, dropped undecoded
        assert agent.intake.bad_in.total >= len(HOSTILE) * 5 and not agent.faults
        assert agent.intake.refusals.total == len(HOSTILE) * (1 + len(rig.agents))  # its inbox; news x3
    rig.submit(six_jobs("o1"))
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=60)


def test_ten_thousand_forged_senders_write_a_few_lines_and_the_counts_reach_the_contracts_answer(caplog):
    rig = Rig()
    attacker = rig.net.bus("attacker")
    agent = rig.agents["r1"]
    inbox = keys.inbox(FLEET, "r2", "r1")  # a live robot's key: decoded (no ACL in the lab default)
    with caplog.at_level(logging.WARNING, "tendernet.agent"):
        for k in range(10_000):
            attacker.put(inbox, msgspec.msgpack.encode({"type": "confirm", "v": 1, "sender": f"forged{k}",
                                                        "msg_id": "m", "order_id": "o", "round": -1}))
            if k % 400 == 0:
                rig.sweep(0.5)  # 12.5 s of fake time in all
        rig.sweep()
    lines = [r for r in caplog.records if r.name == "tendernet.agent" and "bad message" in r.getMessage()]
    assert agent.intake.bad_in.total == 10_000
    assert agent.intake.bad_in.counts[(inbox, "confirm")] == 10_000  # one key, however many senders
    assert 1 <= len(lines) <= 3, [r.getMessage() for r in lines]  # one per key per 10 s
    assert len(agent.intake.bad) <= 257  # the claimed-sender counter is bounded too
    (raw,) = [r for _k, r in rig.feeder.query(keys.contracts(FLEET, "r1"))]
    answer = decode(raw)
    assert isinstance(answer, Contracts) and answer.bad_in == {inbox: 10_000}


def test_the_rate_limits_and_the_summary():
    log = logging.getLogger("test.badlog")
    lines: list[str] = []

    class Keep(logging.Handler):
        def emit(self, record: logging.LogRecord) -> None:
            lines.append(record.getMessage())

    handler = Keep()
    log.addHandler(handler)
    try:
        bad = BadMessages(log)
        for k in range(5000):  # 5000 distinct keys in 5 s: the global cap holds
            bad.record(f"tn/f/order/o{k}", "order", "x", "junk", now=k / 1000)
        assert len(lines) == WARN_CAP_PER_WINDOW
        assert len(bad.counts) == MAX_TRACKED and bad.total == 5000  # invented keys do not grow memory
        bad.tick(WINDOW_S + 1)
        assert len(lines) == WARN_CAP_PER_WINDOW + 1 and "4980 more bad messages" in lines[-1]
        assert sum(bad.by_key().values()) == 5000
    finally:
        log.removeHandler(handler)


def test_the_counts_always_fit_in_a_contracts_answer():
    """300 junk keys: the table stays within the wire's bound on bad_in, so the answer still decodes."""
    import logging

    from tendernet.protocol.badlog import BadMessages
    from tendernet.protocol.messages import Contracts, decode, encode

    bad = BadMessages(logging.getLogger("test"))
    for k in range(300):
        bad.record(f"tn/f/tender/o{k}/news", "?", "?", "junk", float(k))
    answer = Contracts(sender="r1", msg_id="m", robot="r1", contracts=[], bad_in=bad.by_key())
    assert decode(encode(answer)).bad_in == bad.by_key()
