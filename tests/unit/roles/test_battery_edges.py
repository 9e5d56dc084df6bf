"""Battery edge cases (issue 11): a job beyond a full charge is reported, not retried for ever;
a transfer the receiver cannot afford is declined and the job stays with its holder."""

from __future__ import annotations

import logging

import numpy as np

from tendernet.agent.roles.battery import BatteryGuard
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.tenderer import OrderTender
from tendernet.protocol.energy import BatterySettings, drain_per_s
from tendernet.protocol.messages import (
    Award,
    Bid,
    CallForBids,
    Cancel,
    Capabilities,
    Confirm,
    Decline,
    HeldContract,
    JobSpec,
    NoBid,
    Order,
)
from tests.unit.roles.test_roles import nid

BAT = BatterySettings(life_empty_h=1.0, life_full_h=0.5, reserve=0.1, low=0.3)
CHARGERS = [(0.0, 0.0)]
# metres a full charge drives (loaded draw of an empty job: the empty draw), the reserve kept
FULL_M = 0.9 / drain_per_s(BAT, "drive")


def _bidder(robot: str, soc: float) -> Bidder:
    b = Bidder(RobotSpec(robot, (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid)
    b.battery = BatteryGuard(BAT, lambda: soc, drive_speed=1.0, chargers=CHARGERS)
    return b


HUGE = JobSpec(job_id="huge", at=(FULL_M, 0.0))  # there and back: twice a full charge
NEAR = JobSpec(job_id="near", at=(1.0, 0.0))


def _cfp(*jobs: JobSpec, rnd: int = 1) -> CallForBids:
    return CallForBids(sender="t", msg_id=nid(), order_id="o", round=rnd, tenderer="t", pool=list(jobs))


def test_a_bidder_names_the_jobs_beyond_a_full_charge_and_still_bids_for_the_rest():
    b = _bidder("a", soc=1.0)
    alone = b.on_cfp(_cfp(HUGE))
    assert isinstance(alone, NoBid) and alone.beyond_battery == ["huge"] and "full charge" in alone.reason
    both = b.on_cfp(_cfp(HUGE, NEAR, rnd=2))
    assert isinstance(both, Bid) and both.job_id == "near" and both.beyond_battery == ["huge"]


def test_an_award_beyond_a_full_charge_is_declined():
    d = _bidder("a", soc=1.0).on_award(Award(sender="t", msg_id=nid(), order_id="o", round=1, robot="a", job=HUGE))
    assert isinstance(d, Decline) and "full charge" in d.reason


def _caps(*robots: str) -> dict[str, Capabilities]:
    return {r: Capabilities(sender=r, msg_id=nid(), robot=r, capabilities={"move": 1}, speed=1.0, position=(0.0, 0.0))
            for r in robots}


def test_a_job_beyond_every_robots_full_charge_is_reported_unassignable_and_the_rest_allocated(caplog):
    order = Order(sender="f", msg_id=nid(), order_id="o", jobs=[HUGE, NEAR])
    t = OrderTender(order=order, me="t", next_id=nid, pool={j.job_id: j for j in order.jobs})
    bidders = {r: _bidder(r, soc=1.0) for r in ("a", "b")}
    live = _caps("a", "b")
    now = 0.0
    with caplog.at_level(logging.WARNING):
        for _ in range(60):  # bounded: a few rounds allocate two jobs
            for s in t.tick(now, live):
                if isinstance(s.msg, CallForBids):
                    t.on_answer(bidders[s.target].on_cfp(s.msg))
                elif isinstance(s.msg, Award):
                    reply = bidders[s.msg.robot].on_award(s.msg)
                    if isinstance(reply, Confirm):
                        t.on_confirm(reply, now)
                    else:
                        t.on_decline(reply, now)
            now += 0.1
            if t.phase == "done":
                break
    assert t.phase == "done"
    assert t.unassignable == ["huge"] and set(t.assigned) == {"near"}
    assert t.state().unassignable == ["huge"]  # in the order state, as an incapable job is
    assert any("huge is unassignable" in r.getMessage() and "full charge" in r.getMessage() for r in caplog.records)


def test_a_job_one_robot_cannot_afford_goes_to_another_that_can():
    order = Order(sender="f", msg_id=nid(), order_id="o", jobs=[HUGE])
    t = OrderTender(order=order, me="t", next_id=nid, pool={"huge": HUGE})
    small = _bidder("a", soc=1.0)
    big = Bidder(RobotSpec("b", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid)
    big.battery = BatteryGuard(BatterySettings(life_empty_h=10.0, life_full_h=5.0), lambda: 1.0, drive_speed=1.0,
                               chargers=CHARGERS)
    bidders = {"a": small, "b": big}
    now = 0.0
    for _ in range(60):
        for s in t.tick(now, _caps("a", "b")):
            if isinstance(s.msg, CallForBids):
                t.on_answer(bidders[s.target].on_cfp(s.msg))
            elif isinstance(s.msg, Award):
                reply = bidders[s.msg.robot].on_award(s.msg)
                assert isinstance(reply, Confirm)
                t.on_confirm(reply, now)
        now += 0.1
        if t.phase == "done":
            break
    assert t.assigned == {"huge": "b"} and t.unassignable == []


def test_a_transfer_the_receiver_cannot_afford_is_declined_and_the_job_stays_with_its_holder():
    far = JobSpec(job_id="far", at=(0.3 * FULL_M, 0.0))  # about 0.6 of a charge there and home
    order = Order(sender="f", msg_id=nid(), order_id="o", jobs=[far])
    t = OrderTender(order=order, me="t", next_id=nid, pool={}, assigned={"far": "a"})
    holder = _bidder("a", soc=1.0)
    holder.held = [HeldContract(order_id="o", job=far, tenderer="t")]
    receiver = _bidder("b", soc=0.4)  # would end below the reserve
    t.start_transfers([("far", "a", "b")], 0.0)
    sent = []
    for k in range(20):
        for s in t.tick(k * 0.1, _caps("a", "b")):
            sent.append(s)
            if isinstance(s.msg, Award):
                reply = receiver.on_award(s.msg)
                assert isinstance(reply, Decline) and "battery" in reply.reason
                t.on_decline(reply, k * 0.1)
    assert any(isinstance(s.msg, Award) and s.msg.robot == "b" for s in sent)
    assert not any(isinstance(s.msg, Cancel) for s in sent)  # the holder is never told to let go
    assert t.assigned == {"far": "a"} and [h.job.job_id for h in holder.held] == ["far"]
    assert receiver.held == [] and t.settled()


# --- an idle robot low on charge parks on a free charger --------------------------------

def test_the_chargers_other_robots_stand_at_are_tried_last():
    from tendernet.agent.roles.battery import charger_order

    chargers = [(0.0, 10.0), (3.0, 10.0), (6.0, 10.0)]
    # home (0) first, then the nearest; a robot parked at home and one at charger 2: 1 first
    assert charger_order(chargers, (5.0, 9.0), home=(0.0, 10.0)) == [0, 2, 1]
    assert charger_order(chargers, (5.0, 9.0), home=(0.0, 10.0), taken=[(0.1, 10.2), (6.0, 10.0)]) == [1, 0, 2]


def test_an_idle_robot_low_on_charge_drives_to_a_free_charger_not_to_its_occupied_home():
    from tendernet.agent.drivers.base import DriverState
    from tendernet.agent.roles.battery import Recharger
    from tendernet.agent.roles.executor import Executor
    from tests.fakes import Command, FakeDriver

    class ChargingDriver(FakeDriver):
        def charge(self, cmd_id: str, job_id: str = "") -> None:
            self.commands.append(Command("charge", cmd_id, job_id))

    chargers = [(0.0, 10.0), (3.0, 10.0), (6.0, 10.0)]
    bidder = Bidder(RobotSpec("r", (0.0, 10.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0),
                    next_id=nid)
    driver = ChargingDriver(DriverState(0.5, 8.0, "idle", 0.0, soc=0.2))
    # another robot, idle after charging, stands on r's home charger
    rc = Recharger(BAT, chargers, driver, nid, home=(0.0, 10.0), on_moved=bidder.moved_to,
                   taken=lambda: [(0.0, 10.0)])
    Executor(bidder, driver, nid, recharger=rc).tick(0.0)
    assert driver.last.action == "goto" and (driver.last.x, driver.last.y) == (3.0, 10.0) and rc.away
