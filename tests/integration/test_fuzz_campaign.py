"""Issue 9, slow: the fuzz campaign (> 10^5 seeded inputs) and hostile messages on a real fleet.

The campaign is the unit sample's families (tests/wirefuzz.py) on more inputs and other
seeds.  The fleet test starts real agent processes on 127.0.0.1, publishes the
deep-nesting message (and a few other hostile shapes) on every key an agent subscribes
to, answers its contracts queries with it, and checks that no process died and that the
fleet then still allocates ``paper-fig10``.
"""

from __future__ import annotations

import time

import pytest

from tendernet.agent.catalog import load_instance
from tendernet.agent.runtime.feeder import holders, jobs_of
from tendernet.protocol import keys
from tendernet.protocol.bus import Bus, peer_config
from tests.integration.conftest import wait_until
from tests.wirefuzz import run

pytestmark = pytest.mark.slow

HOSTILE = [b"\x91" * 1000 + b"\xc0", b"\x81\xa1a" * 1000 + b"\xc0", b"\x81\xa1a" * 10_000 + b"\xc0",
           b"\xdd\xff\xff\xff\xff", b"\xc1 garbage"]


@pytest.mark.parametrize("seed", [2026, 7])
def test_the_fuzz_campaign_finds_no_escape(seed):
    report = run(seed=seed, n=60_000)
    print(f"seed {seed}: {report.line()}")
    assert report.escapes == [], f"seed {seed}: {report.escapes[:5]}"
    assert report.inputs == 60_000  # two seeds: 1.2 * 10^5 inputs in all


def test_deep_nesting_on_every_key_kills_no_agent_and_the_fleet_still_allocates(running_fleet):
    inst = load_instance("paper-fig10")
    fleet, client = running_fleet(inst)
    config = client.config
    f = config.name
    robots = [r.id for r in config.robots]
    dial = [r.listen for r in config.robots]
    with Bus(peer_config([], dial, config.zenoh.lease_ms)) as attacker:
        answer = iter(HOSTILE * 1000)  # bounded: at most this many answers to contracts queries
        attacker.serve(keys.contracts(f, "evil"), lambda: next(answer, HOSTILE[0]))
        wait_until(lambda: set(robots) <= {keys.robot_of(k) for k in attacker.live_tokens(keys.alive_all(f))},
                   30.0, "the attacker's session sees every robot")  # it has joined the peers
        targets = [keys.order(f, "evil", "wave0"), keys.order(f, "evil", "evil"), keys.news(f, "evil", "wave0"),
                   keys.news(f, "evil", "evil"), keys.caps(f, "evil")]
        for r in robots:  # on every robot's keys too: without an ACL anyone can put there
            targets += [keys.inbox(f, "evil", r), keys.caps(f, r), keys.news(f, r, "wave0")]
            targets += [keys.inbox(f, r, other) for other in robots]
        for _ in range(3):
            for key in targets:
                for payload in HOSTILE:
                    attacker.put(key, payload)
            time.sleep(0.3)  # three bursts spread over a second, not one: the flood is the thing under test
        # a last hostile message on a key of its own: once an agent counted it, it has taken in
        # everything the attacker sent before (one link, in order), and lived or died of it
        sentinel = keys.caps(f, "evil-last")
        attacker.put(sentinel, HOSTILE[0])

        def all_took_it_in() -> bool:
            fleet.check()  # no agent died
            answers = client.contracts()
            return set(robots) <= set(answers) and all(answers[r].bad_in.get(sentinel, 0) >= 1 for r in robots)

        wait_until(all_took_it_in, 30.0, "every agent counted the last hostile message")
        assert robots and set(robots) <= client.live()
        order = client.order("wave0", jobs_of(inst, 0))
        for key in targets[:6]:  # and again while the order is being tendered
            for payload in HOSTILE:
                attacker.put(key, payload)
        contracts = client.wait_allocated(order, 90.0)  # queries the contracts, the attacker's included
    held = holders(contracts, "wave0")
    assert sorted(held) == sorted(t.id for t in inst.tasks if t.wave == 0)
    assert all(len(h) == 1 for h in held.values())
    fleet.check()
    for r in robots:  # each agent counted what it dropped, and wrote a few lines, not one per message
        text = fleet.log_path(r).read_text(errors="replace")
        assert "Traceback" not in text and "RecursionError" not in text, text[-2000:]
        assert 1 <= text.count("dropping bad message") <= 40, text[-2000:]
        assert contracts[r].bad_in, r
