"""The agent loop on a FakeNetwork: dispatch, the rightful-tenderer guard, bad input, whole negotiations.

Every agent runs in this thread through ``Agent.step(0)``; time is a FakeClock moved by
hand, so a negotiation that takes seconds of protocol time takes milliseconds here.
"""

from __future__ import annotations

import itertools
from collections import Counter

import msgspec
import pytest

from tendernet.agent.roles.election import ranking, tenderer_of
from tendernet.agent.runtime.agent import Agent
from tendernet.protocol import keys
from tendernet.protocol.fleet import FleetConfig, RobotEntry, TimingSettings
from tendernet.protocol.messages import (
    Award,
    Awarded,
    Bid,
    CallForBids,
    Cancel,
    Capabilities,
    Clock,
    Confirm,
    Contracts,
    CreditUpdate,
    Decline,
    DriveEvent,
    JobSpec,
    NoBid,
    Order,
    OrderState,
    Progress,
    Result,
    decode,
    encode,
)
from tests.fakes import FakeBus, FakeClock, FakeDriver, FakeNetwork

FLEET = "f"
ROBOTS = {"r1": (0.0, 0.0), "r2": (10.0, 0.0), "r3": (5.0, 8.0)}


def fleet_config(robots: dict[str, tuple[float, float]] = ROBOTS, timing: TimingSettings | None = None
                 ) -> FleetConfig:
    entries = [RobotEntry(id=r, start=p, speed=1.0, capabilities={"move": 1}, listen=f"tcp/127.0.0.1:{7500 + k}")
               for k, (r, p) in enumerate(robots.items())]
    return FleetConfig(name=FLEET, robots=entries,
                       timing=timing or TimingSettings(bid_deadline_s=1.0, confirm_deadline_s=0.5))


def six_jobs(order_id: str = "o1") -> Order:
    at = [(1.0, 1.0), (9.0, 1.0), (5.0, 7.0), (2.0, 0.5), (11.0, 2.0), (4.0, 9.0)]
    return Order(sender="feeder", msg_id=f"{order_id}.m", order_id=order_id,
                 jobs=[JobSpec(job_id=f"j{k}", at=p) for k, p in enumerate(at)])


class Rig:
    """Agents of one fleet on one FakeNetwork, a feeder bus, and the clock they share."""

    def __init__(self, robots=ROBOTS, drop: float = 0.0, seed: int = 0, drivers: bool = False,
                 timing: TimingSettings | None = None) -> None:
        self.clock = FakeClock(100.0)
        self.net = FakeNetwork(drop=drop, seed=seed)
        self.cfg = fleet_config(robots, timing)
        self.agents: dict[str, Agent] = {}
        self.drivers: dict[str, FakeDriver] = {}
        for k, r in enumerate(robots):
            agent = Agent(self.cfg, r, seed=seed + k, clock=self.clock)
            driver = FakeDriver() if drivers else None
            agent.open(bus=self.net.bus(r), driver=driver)
            self.agents[r] = agent
            if driver is not None:
                self.drivers[r] = driver
        self.feeder = self.net.bus("feeder")
        self.dead: set[str] = set()
        self.frozen: set[str] = set()  # not stepped (SIGSTOP); cut off by a partition of their bus
        self.orders: list[Order] = []
        self.steps = 0

    @property
    def live(self) -> dict[str, Agent]:
        return {r: a for r, a in self.agents.items() if r not in self.dead}

    def submit(self, order: Order) -> None:
        self.orders.append(order)
        self.feeder.put(keys.order(FLEET, order.sender, order.order_id), encode(order))

    def sweep(self, dt: float = 0.05) -> None:
        for r, agent in self.live.items():
            if r not in self.frozen:
                agent.step(0)
        self.clock.advance(dt)
        self.steps += 1
        if self.steps % 20 == 0:  # the feeder repeats an order until every agent has it
            for order in self.orders:
                if any(order.order_id not in a.book.orders for a in self.live.values()):
                    self.feeder.put(keys.order(FLEET, order.sender, order.order_id), encode(order))

    def run_until(self, done, max_s: float = 120.0, dt: float = 0.05) -> float:
        """Sweep until ``done()``; fails (never hangs) after ``max_s`` of fake time."""
        t0 = self.clock()
        while not done():
            if self.clock() - t0 > max_s:
                pytest.fail(f"not done after {max_s} s of fake time: {self.describe()}")
            self.sweep(dt)
        return self.clock() - t0

    def allocate_six(self, max_s: float = 60.0) -> float:
        """Let the agents see each other, submit the six-job order o1, run until it is allocated once."""
        for _ in range(5):
            self.sweep()
        self.submit(six_jobs())
        return self.run_until(lambda: self.allocated_once("o1"), max_s=max_s)

    def finish_commands(self) -> None:
        """Each robot arrives where its last command sent it (the drivers' commands complete)."""
        for driver in self.drivers.values():
            if driver.commands and driver.last.cmd_id not in {c.cmd_id for c in driver.completed}:
                driver.complete(driver.last.cmd_id)

    def freeze(self, *robots: str) -> None:
        """SIGSTOP past the lease: not stepped, and cut off (the others see its token go)."""
        self.frozen |= set(robots)
        self.net.partition({self.agents[r].bus.name for r in self.frozen})

    def thaw(self, blind: set[str] | frozenset[str] = frozenset()) -> None:
        """SIGCONT: it runs again with the state it had, and the links come back; ``blind``:
        robots whose liveliness view does not (see FakeNetwork.heal)."""
        for r in self.frozen:
            self.agents[r].bus.pauses += 1  # what the bus's pause watch sees after a SIGCONT
        self.frozen.clear()
        self.net.heal({self.agents[r].bus.name for r in blind})

    def kill(self, robot: str) -> None:
        self.agents[robot].bus.kill()
        self.dead.add(robot)

    def holders(self, order_id: str) -> dict[str, list[str]]:
        out: dict[str, list[str]] = {j.job_id: [] for o in self.orders if o.order_id == order_id for j in o.jobs}
        for r, a in sorted(self.live.items()):
            for h in a.bidder.held:
                if h.order_id == order_id:
                    out.setdefault(h.job.job_id, []).append(r)
        return out

    def tender(self, order_id: str):
        t = tenderer_of(order_id, self.live)
        return self.agents[t].book.tenders.get(order_id)

    def allocated_once(self, order_id: str) -> bool:
        tender = self.tender(order_id)
        holders = self.holders(order_id)
        return (tender is not None and tender.settled() and all(len(h) == 1 for h in holders.values())
                and {j: h[0] for j, h in holders.items()} == tender.assigned)

    def describe(self) -> str:
        t = {o.order_id: self.tender(o.order_id) for o in self.orders}
        return (f"holders={ {o: self.holders(o) for o in t} } "
                f"tenders={ {o: (x.phase, x.assigned, sorted(x.pool)) if x else None for o, x in t.items()} }")


def drain(bus: FakeBus) -> list:
    out = []
    while not bus.events.empty():
        ev = bus.events.get_nowait()
        if ev.kind == "msg":
            out.append(decode(ev.payload))
    return out


# --- one agent, driven message by message -------------------------------------------------


@pytest.fixture
def lone():
    """Agent r1 on a network with two bare peers r2, r3 (tokens only) listening to replies."""
    clock = FakeClock(100.0)
    net = FakeNetwork()
    agent = Agent(fleet_config(), "r1", clock=clock)
    agent.open(bus=net.bus("r1"))
    peers = {}
    for r in ("r2", "r3"):
        peers[r] = net.bus(r)
        peers[r].declare_token(keys.alive(FLEET, r))
        peers[r].subscribe(keys.inbox_of(FLEET, r))
    agent.step(0)
    assert agent.members.live == {"r1", "r2", "r3"}
    return agent, peers, clock


def foreign_order(agent: Agent) -> str:
    """An order id whose elected tenderer (over r1, r2, r3) is not r1."""
    return next(o for o in (f"o{k}" for k in range(100)) if tenderer_of(o, agent.members.live) != "r1")


def send(peer: FakeBus, agent: Agent, msg, key: str | None = None) -> None:
    peer.put(key or keys.inbox(FLEET, msg.sender, agent.me.id), encode(msg))
    agent.step(0)


JOB = JobSpec(job_id="j", at=(1.0, 0.0))


class StubTender:
    """Stands in for an OrderTender: records which handler got which message.

    It satisfies the agent's ``Tender`` protocol in full (checked by mypy and by
    tests/unit/test_protocols.py): a stub that lacks a method the loop calls raises on every
    step, and the rig's fault check (tests/conftest.py) fails the test."""

    def __init__(self, order_id: str = "o") -> None:
        self.calls: list[tuple[str, object]] = []
        self.order = Order(sender="feeder", msg_id=f"{order_id}.m", order_id=order_id, jobs=[JOB])
        self.epoch, self.objective, self.improved, self.changed_at = 0, "distance", False, 0.0
        self.assigned: dict[str, str] = {}
        self.completed: set[str] = set()
        self.cfp: CallForBids | None = None
        self.phase, self.round, self.repairs = "idle", 0, 0
        self.suspects: list[tuple[str, str, str]] = []
        self.latencies: list[float] = []
        self.awards = self.messages_out = 0
        self.first_open: float | None = None
        self.confirmed_at: dict[str, float] = {}

    def on_answer(self, m):
        self.calls.append(("on_answer", m))

    def on_confirm(self, m, now):
        self.calls.append(("on_confirm", m))
        return []

    def on_decline(self, m, now):
        self.calls.append(("on_decline", m))

    def on_result(self, m, now):
        self.calls.append(("on_result", m))
        return []

    def on_progress(self, m):
        self.calls.append(("on_progress", m))

    def may_report(self, robot, job_id):
        return True

    def on_robot_lost(self, robot, now):
        self.calls.append(("on_robot_lost", robot))

    def tick(self, now, live, known=None):
        return []

    def settled(self):
        return False

    def open_jobs(self):
        return False

    def wants_improvement(self):
        return False

    def start_transfers(self, transfers, now, planned=None):
        self.calls.append(("start_transfers", transfers))

    def state_worth_repeating(self, now):
        return False

    def state(self):
        return OrderState(sender="r1", msg_id="s", order_id=self.order.order_id, tenderer="r1", assigned={}, pool=[],
                          epoch=self.epoch)

    def reconcile(self, lists, now):
        return []


H = {"sender": "r2", "msg_id": "x1"}
TO_TENDER = [
    (Bid(**H, order_id="o", round=1, robot="r2", job_id="j", bid=1.0, new_cost=1.0, completion_s=1.0,
         current_s=0.0), "on_answer"),
    (NoBid(**H, order_id="o", round=1, robot="r2"), "on_answer"),
    (Confirm(**H, order_id="o", round=1, robot="r2", job_id="j"), "on_confirm"),
    (Decline(**H, order_id="o", round=1, robot="r2", job_id="j"), "on_decline"),
    (Result(**H, robot="r2", order_id="o", job_id="j", completed=True), "on_result"),
    (Progress(**H, robot="r2", order_id="o", job_id="j", state="started"), "on_progress"),
]
TO_BIDDER = [
    (CallForBids(**H, order_id="o", round=1, tenderer="r2", pool=[JOB]), "on_cfp"),
    (Award(**H, order_id="o", round=1, robot="r1", job=JOB), "on_award"),
    (Cancel(**H, order_id="o", job_id="j", robot="r1"), "on_cancel"),
    (OrderState(**H, order_id="o", tenderer="r2", assigned={}, pool=["j"]), "on_state"),
    (Awarded(**H, order_id="o", round=1, awarded={"j": "r2"}), "on_awarded"),
]
IGNORED = [
    Cancel(**H, order_id="o", job_id="j", robot="r3"),  # another robot's contract
    Contracts(**H, robot="r2", contracts=[]),
    DriveEvent(**H, robot="r1", cmd_id="c", kind="done", t=0.0),
    Clock(**H, t=1.0, speedup=10.0),
]
BIDDER_HANDLERS = ("on_cfp", "on_award", "on_cancel", "on_state", "on_awarded")


def spy_bidder(agent: Agent, monkeypatch) -> list[tuple[str, object]]:
    calls: list[tuple[str, object]] = []
    for name in BIDDER_HANDLERS:
        real = getattr(agent.bidder, name)

        def spy(msg, *a, _name=name, _real=real, **k):
            calls.append((_name, msg))
            return _real(msg, *a, **k)

        monkeypatch.setattr(agent.bidder, name, spy)
    return calls


@pytest.mark.parametrize(("msg", "handler"), TO_TENDER, ids=lambda v: v if isinstance(v, str) else type(v).__name__)
def test_dispatch_routes_answers_and_feedback_to_the_order_s_tender(lone, monkeypatch, msg, handler):
    agent, peers, _ = lone
    stub, other = StubTender(), StubTender()
    agent.book.start_tender("o", stub)
    agent.book.start_tender("zz", other)
    bidder_calls = spy_bidder(agent, monkeypatch)
    send(peers["r2"], agent, msg)
    assert stub.calls == [(handler, msg)] and other.calls == [] and bidder_calls == []
    send(peers["r2"], agent, msgspec.structs.replace(msg, order_id="unknown"))  # no tender: dropped quietly
    assert len(stub.calls) == 1 and not agent.intake.bad


@pytest.mark.parametrize(("msg", "handler"), TO_BIDDER, ids=lambda v: v if isinstance(v, str) else type(v).__name__)
def test_dispatch_routes_calls_awards_and_news_to_the_bidder(lone, monkeypatch, msg, handler):
    agent, peers, _ = lone
    stub = StubTender()
    agent.book.start_tender("zz", stub)  # another order's tender (its own replies to "o" go to nobody here)
    calls = spy_bidder(agent, monkeypatch)
    send(peers["r2"], agent, msg)
    assert calls == [(handler, msg)] and stub.calls == [] and not agent.intake.bad


def test_dispatch_keeps_capabilities_orders_and_its_own_credit(lone, monkeypatch):
    agent, peers, _ = lone
    calls = spy_bidder(agent, monkeypatch)
    caps = Capabilities(**H, robot="r2", capabilities={"move": 1.0}, speed=2.0, position=(3.0, 4.0))
    send(peers["r2"], agent, caps, keys.caps(FLEET, "r2"))
    assert agent.members.caps["r2"] == caps
    order = six_jobs(foreign_order(agent))
    send(peers["r2"], agent, order, keys.order(FLEET, order.sender, order.order_id))
    assert agent.book.orders[order.order_id] == order and agent.book.claimed_by[order.order_id] != "r1"
    assert order.order_id not in agent.book.tenders
    send(peers["r2"], agent, CreditUpdate(**H, robot="r1", kind="move", credit=7.0))
    assert agent.bidder.credit == {} and agent.intake.refusals.total == 1  # no contract with r2 yet
    send(peers["r2"], agent, Award(**H, order_id="o", round=1, robot="r1", job=JOB))  # r2 tenders "o"
    send(peers["r2"], agent, CreditUpdate(**H, robot="r1", kind="move", credit=7.0))
    send(peers["r2"], agent, CreditUpdate(**H, robot="r3", kind="move", credit=1.0))  # someone else's
    assert agent.bidder.credit == {"move": 7.0}
    for msg in IGNORED:
        send(peers["r2"], agent, msg)
    assert [c for c, _ in calls] == ["on_award"] and not agent.intake.bad


R3 = {"sender": "r3", "msg_id": "x3"}  # r3: a live robot, but not the tenderer of order "o" (r2 is)
BEYOND_AUTHORITY = [
    Capabilities(**R3, robot="r2", capabilities={}, speed=1.0, position=(0.0, 0.0)),
    Bid(**R3, order_id="o", round=1, robot="r2", job_id="j", bid=1.0, new_cost=1.0, completion_s=1.0, current_s=0.0),
    Confirm(**R3, order_id="o", round=1, robot="r2", job_id="j"),
    Result(**R3, robot="r2", order_id="o", job_id="j", completed=False),
    Progress(**R3, robot="r2", order_id="o", job_id="j", state="started"),
    CallForBids(**R3, order_id="o", round=1, tenderer="r3", pool=[JOB]),
    CallForBids(**R3, order_id="o", round=1, tenderer="r2", pool=[JOB]),  # naming the rightful one is not enough
    Cancel(**R3, order_id="o", job_id="j", robot="r1"),
    OrderState(**R3, order_id="o", tenderer="r3", assigned={"j": "r3"}, pool=[]),
    Awarded(**R3, order_id="o", round=1, awarded={"j": "r3"}),
    CreditUpdate(**H, robot="r2", kind="move", credit=1e12),  # beyond beta, whoever it is for
]


@pytest.mark.parametrize("msg", BEYOND_AUTHORITY, ids=lambda m: type(m).__name__)
def test_a_message_beyond_its_sender_s_authority_is_refused_and_counted(lone, monkeypatch, msg):
    """Issue 9: a forged cancel, order state, bid, result or credit update changes nothing."""
    agent, peers, _ = lone
    send(peers["r2"], agent, Award(**H, order_id="o", round=1, robot="r1", job=JOB))  # r1 holds o/j from r2
    stub = StubTender()
    stub.epoch = 1  # what it tenders is a take-over: r3's state at epoch 0 is below it (ties: test_claims)
    agent.book.start_tender("o", stub)
    calls = spy_bidder(agent, monkeypatch)
    before = (list(agent.bidder.held), dict(agent.members.caps), dict(agent.bidder.credit))
    drain(peers["r2"])
    send(peers["r3"] if msg.sender == "r3" else peers["r2"], agent, msg)
    assert calls == [] and stub.calls == [] and drain(peers["r2"]) == []
    assert (list(agent.bidder.held), dict(agent.members.caps), dict(agent.bidder.credit)) == before
    assert agent.intake.refusals.total == 1 and not agent.intake.bad
    by_key = (keys.inbox(FLEET, msg.sender, "r1"), type(msg).__name__)
    assert next(iter(agent.intake.refusals.counts)) == by_key


def test_the_rightful_tenderer_may_cancel_and_state(lone):
    agent, peers, _ = lone
    send(peers["r2"], agent, Award(**H, order_id="o", round=1, robot="r1", job=JOB))
    send(peers["r2"], agent, OrderState(**H, order_id="o", tenderer="r2", assigned={"j": "r1"}, pool=[]))
    assert agent.bidder.holds("o", "j")
    send(peers["r2"], agent, Cancel(**H, order_id="o", job_id="j", robot="r1"))
    assert not agent.bidder.holds("o", "j") and not agent.intake.refusals.total


def test_an_order_this_agent_is_elected_for_is_tendered_by_it(lone):
    agent, peers, _ = lone
    mine = next(o for o in (f"o{k}" for k in range(100)) if tenderer_of(o, agent.members.live) == "r1")
    send(peers["r2"], agent, six_jobs(mine), keys.order(FLEET, "feeder", mine))
    assert mine in agent.book.tenders and agent.book.claimed_by[mine] == "r1"
    agent.step(0)  # the first round opens: a call to every live robot whose capabilities it knows (itself)
    calls = [(k, decode(p)) for k, p in agent.bus.puts if isinstance(decode(p), CallForBids)]
    expected = [(keys.inbox(FLEET, "r1", "r1"), "r1", mine, 6)]
    assert [(k, m.tenderer, m.order_id, len(m.pool) + len(m.pool_ids)) for k, m in calls] == expected


def test_an_award_from_a_peer_that_is_not_the_elected_tenderer_is_declined(lone):
    agent, peers, _ = lone
    order_id = foreign_order(agent)
    rightful = tenderer_of(order_id, agent.members.live)
    impostor = next(r for r in ("r2", "r3") if r != rightful)
    send(peers[rightful], agent, six_jobs(order_id), keys.order(FLEET, "feeder", order_id))
    drain(peers[rightful])
    job = six_jobs(order_id).jobs[0]
    send(peers[impostor], agent, Award(sender=impostor, msg_id="a1", order_id=order_id, round=1, robot="r1",
                                       job=job))
    (reply,) = drain(peers[rightful])
    assert isinstance(reply, Decline) and "not the tenderer" in reply.reason and agent.bidder.held == []
    send(peers[rightful], agent, Award(sender=rightful, msg_id="a2", order_id=order_id, round=1, robot="r1",
                                       job=job))
    (reply,) = drain(peers[rightful])
    assert isinstance(reply, Confirm) and agent.bidder.holds(order_id, job.job_id)


def test_a_call_for_bids_from_a_peer_that_is_not_the_elected_tenderer_is_ignored(lone):
    agent, peers, _ = lone
    order_id = foreign_order(agent)
    rightful = tenderer_of(order_id, agent.members.live)
    impostor = next(r for r in ("r2", "r3") if r != rightful)
    send(peers[rightful], agent, six_jobs(order_id), keys.order(FLEET, "feeder", order_id))
    drain(peers[rightful])
    pool = list(six_jobs(order_id).jobs)
    send(peers[impostor], agent, CallForBids(sender=impostor, msg_id="c1", order_id=order_id, round=1,
                                             tenderer=impostor, pool=pool))
    assert drain(peers[rightful]) == []  # no answer at all
    send(peers[rightful], agent, CallForBids(sender=rightful, msg_id="c2", order_id=order_id, round=1,
                                             tenderer=rightful, pool=pool))
    (reply,) = drain(peers[rightful])
    assert isinstance(reply, Bid) and reply.order_id == order_id and reply.robot == "r1"


@pytest.mark.faults("handler.Cancel")  # the test breaks the bidder's on_cancel on purpose
def test_garbled_and_failing_input_is_counted_never_raised(lone, monkeypatch):
    agent, peers, _ = lone
    inbox = keys.inbox(FLEET, "r2", "r1")
    peers["r2"].put(inbox, b"\xc1\x00 not msgpack")
    peers["r2"].put(inbox, msgspec.msgpack.encode({"type": "confirm", "v": 1, "sender": "r/../x", "msg_id": "m",
                                                    "order_id": "o", "round": 0, "robot": "r", "job_id": "j"}))
    peers["r2"].put(inbox, msgspec.msgpack.encode({"type": "confirm", "v": 9, "sender": "r2", "msg_id": "m"}))

    def broken(msg):
        raise RuntimeError("a role bug")

    monkeypatch.setattr(agent.bidder, "on_cancel", broken)
    peers["r2"].put(inbox, encode(Cancel(**H, order_id="o", job_id="j", robot="r1")))
    agent.step(0)  # must not raise
    assert agent.intake.bad == Counter({("?", "?"): 1, ("r/../x", "confirm"): 1, ("r2", "confirm"): 1,
                                        ("r2", "Cancel"): 1})
    caps = Capabilities(**H, robot="r2", capabilities={}, speed=1.0, position=(0.0, 0.0))
    send(peers["r2"], agent, caps, keys.caps(FLEET, "r2"))
    assert agent.members.caps["r2"] == caps  # and the loop goes on


def test_step_reads_time_only_through_the_clock(lone, monkeypatch):
    agent, peers, clock = lone
    import tendernet.agent.runtime.agent as agent_mod

    def no_wall_clock():
        raise AssertionError("the loop read the wall clock")

    monkeypatch.setattr(agent_mod.time, "monotonic", no_wall_clock)
    order_id = next(o for o in (f"o{k}" for k in range(100)) if tenderer_of(o, agent.members.live) == "r1")
    send(peers["r2"], agent, six_jobs(order_id), keys.order(FLEET, "feeder", order_id))
    announced = []
    peers["r3"].subscribe(keys.caps_all(FLEET), callback=lambda k, p: announced.append(clock()))
    for _ in range(100):
        agent.step(0)
        clock.advance(0.1)
    # every announce_s = 2 s of fake time (rounded up to the next step), from the clock alone
    assert len(announced) == 4 and all(2.0 <= b - a < 2.15 for a, b in itertools.pairwise(announced))


# --- whole fleets ---------------------------------------------------------------------------


def test_three_agents_allocate_a_six_job_order_each_job_held_once():
    rig = Rig()
    took = rig.allocate_six()
    assert took < 30
    for _ in range(100):  # and it stays that way
        rig.sweep()
    assert rig.allocated_once("o1")
    held = sorted(j for hs in rig.holders("o1").values() for j in hs)
    assert len(held) == 6 and len(set(held)) >= 2  # spread over the fleet, not one robot doing it all
    tenderer = tenderer_of("o1", rig.agents)
    assert all(a.book.claimed_by["o1"] == tenderer for a in rig.agents.values())
    assert not any(a.intake.bad for a in rig.agents.values())


@pytest.mark.parametrize("seed", range(3))
def test_with_20_percent_of_messages_lost_every_job_is_still_held_exactly_once(seed):
    rig = Rig(drop=0.2, seed=seed)
    rig.allocate_six(max_s=300)
    assert rig.net.lost > 0  # the loss really happened
    for _ in range(200):
        rig.sweep()
    assert rig.allocated_once("o1"), rig.describe()


def test_a_tenderer_s_death_hands_the_order_to_the_next_in_the_ranking():
    rig = Rig()
    rig.allocate_six()
    first, second = ranking("o1", rig.agents)[:2]
    lost_jobs = {h.job.job_id for h in rig.agents[first].bidder.held}
    kept = {h.job.job_id: r for r, a in rig.agents.items() if r != first for h in a.bidder.held}
    assert lost_jobs and kept  # the tenderer held some itself; the others too
    rig.kill(first)
    rig.sweep()
    assert "o1" in rig.agents[second].book.tenders  # took over at once, on the gone event
    assert all(a.book.claimed_by["o1"] == second for a in rig.live.values())
    resumed = rig.agents[second].book.tenders["o1"]
    assert resumed.assigned == kept and set(resumed.pool) == lost_jobs  # from the survivors' lists
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=60)
    holders = rig.holders("o1")
    assert sorted(holders) == [f"j{k}" for k in range(6)] and first not in {h[0] for h in holders.values()}
    assert lost_jobs <= set(rig.agents[second].book.tenders["o1"].assigned)


def test_agents_with_drivers_execute_what_they_hold_and_each_result_counts_once():
    rig = Rig(drivers=True)
    for _ in range(5):
        rig.sweep()
    rig.submit(six_jobs())
    everything = {f"j{k}" for k in range(6)}

    def finish_what_runs() -> bool:
        rig.finish_commands()
        tender = rig.tender("o1")
        return tender is not None and tender.completed == everything

    rig.run_until(finish_what_runs, max_s=120)
    for _ in range(50):
        rig.sweep()
    done = [h.job.job_id for a in rig.agents.values() for h in a.bidder.completed]
    assert sorted(done) == sorted(everything) and not any(a.bidder.held for a in rig.agents.values())
    assert all(c.job_id in everything for d in rig.drivers.values() for c in d.commands)  # named its contract
    tender = rig.tender("o1")
    for agent in rig.agents.values():  # one (7) step per completed job: 5 + 2 n, at most beta
        n = len(agent.bidder.completed)
        if n:
            assert tender.credit[(agent.me.id, "move")] == min(5.0 + 2.0 * n, 10.0)
            assert agent.bidder.credit["move"] == tender.credit[(agent.me.id, "move")]  # the news reached it


# --- the authority checks never refuse the protocol's own messages -------------------------


def test_after_a_take_over_the_new_tenderer_s_credit_updates_count():
    """Contracts name the tenderer that awarded them; a take-over does not rewrite them."""
    rig = Rig(drivers=True)
    rig.allocate_six()
    first, second = ranking("o1", rig.agents)[:2]
    rig.kill(first)
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=60)
    everything = {f"j{k}" for k in range(6)}

    def finish() -> bool:
        for r, d in rig.drivers.items():
            if r not in rig.dead and d.commands and d.last.cmd_id not in {c.cmd_id for c in d.completed}:
                d.complete(d.last.cmd_id)
        t = rig.agents[second].book.tenders.get("o1")
        return t is not None and t.completed == everything

    rig.run_until(finish, max_s=120)
    for _ in range(50):
        rig.sweep()
    tender = rig.agents[second].book.tenders["o1"]
    for r, a in rig.live.items():
        assert a.bidder.credit.get("move") == tender.credit.get((r, "move")), (r, dict(a.intake.refusals.counts))


def test_a_former_tenderer_restarted_from_its_journal_drops_what_was_given_away():
    rig = Rig()
    rig.allocate_six()
    first, second = ranking("o1", rig.agents)[:2]
    stale = list(rig.agents[first].bidder.held)
    assert stale
    rig.kill(first)
    rig.run_until(lambda: "o1" in rig.agents[second].book.tenders and rig.agents[second].book.tenders["o1"].settled(),
                  max_s=60)
    restarted = Agent(rig.cfg, first, seed=9, clock=rig.clock)
    restarted.bidder.held = list(stale)  # what its journal held when it died
    restarted.open(bus=rig.net.bus(f"{first}-again"))
    rig.agents[first] = restarted
    rig.dead.discard(first)
    orders, rig.orders = rig.orders, []  # the feeder is gone: only the tenderer's state can heal it
    for _ in range(300):
        rig.sweep()
    rig.orders = orders
    assert restarted.authority.rightful("o1") == second and not restarted.intake.refusals.total
    assert all(len(h) == 1 for h in rig.holders("o1").values()), rig.holders("o1")


def test_a_negative_bid_is_legitimate_and_counts():
    """(14): when the GA re-orders the list better than it stood, C(S+t) - C(S) < 0."""
    import numpy as np

    from tendernet.agent.roles.bidder import Bidder, RobotSpec

    b = Bidder(RobotSpec("r1", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0),
               next_id=lambda: "m")
    for k, x in enumerate((10.0, 1.0)):  # a list in a poor order: far first, near second
        b.on_award(Award(sender="t", msg_id=f"a{k}", order_id="o", round=k, robot="r1",
                         job=JobSpec(job_id=f"h{k}", at=(x, 0.0))))
    b.held = sorted(b.held, key=lambda h: -h.job.at[0])
    bid = b.on_cfp(CallForBids(sender="t", msg_id="c", order_id="o", round=3, tenderer="t",
                               pool=[JobSpec(job_id="new", at=(11.0, 0.0))]))
    assert isinstance(bid, Bid) and bid.bid < 0
    agent = Agent(fleet_config(), "r1", clock=FakeClock(0.0))
    assert agent.authority.refusal(msgspec.structs.replace(bid, sender="r1", robot="r1"), agent.bidder.held) is None
