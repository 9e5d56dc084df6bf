"""The battery roles: the bidder's reserve rule, and the trip to a charger (a FakeDriver that can charge)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tendernet.agent.drivers.base import DriverState
from tendernet.agent.roles.battery import BatteryGuard, Recharger, charger_order, list_energy, should_charge
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.executor import Executor
from tendernet.protocol.energy import BatterySettings, drain_per_s
from tendernet.protocol.messages import Award, Bid, CallForBids, JobSpec, NoBid
from tests.fakes import Command, FakeDriver

BAT = BatterySettings(life_empty_h=1.0, life_full_h=0.5, reserve=0.1, low=0.3)
CHARGERS = [(0.0, 10.0), (3.0, 10.0), (6.0, 10.0)]
_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


class ChargingDriver(FakeDriver):
    def charge(self, cmd_id: str, job_id: str = "") -> None:
        self.commands.append(Command("charge", cmd_id, job_id))


def test_list_energy_counts_the_route_at_the_loaded_draw_and_the_arm():
    job = JobSpec(job_id="j", at=(10.0, 0.0), service_s=20.0, requires={"payload_kg": 150.0})
    e = list_energy(BAT, 100.0, [job], drive_speed=1.0)
    assert e == pytest.approx(100.0 * drain_per_s(BAT, "drive", 150.0) + 20.0 * drain_per_s(BAT, "arm"))  # 1 piece: 8 s


def _bidder(soc: float, away: bool = False) -> Bidder:
    b = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0), next_id=nid)
    b.battery = BatteryGuard(BAT, lambda: soc, drive_speed=1.0, away=lambda: away)
    return b


def _cfp(x: float) -> CallForBids:
    return CallForBids(sender="t", msg_id=nid(), order_id="o", round=1, tenderer="t",
                       pool=[JobSpec(job_id="j", at=(x, 0.0))])


def test_the_bidder_does_not_bid_for_a_job_it_cannot_finish_above_the_reserve():
    far = 0.15 / drain_per_s(BAT, "drive")  # metres that use 0.15 of a charge: there and back is 0.3
    assert isinstance(_bidder(0.5).on_cfp(_cfp(far / 4)), Bid)  # 0.075 of a charge: 0.425 left
    nobid = _bidder(0.5).on_cfp(_cfp(far))  # 0.15 there (the route ends at the job): 0.35 left, fine
    assert isinstance(nobid, Bid)
    refused = _bidder(0.2).on_cfp(_cfp(far))  # 0.05 left: below the reserve
    assert isinstance(refused, NoBid) and "battery" in refused.reason
    assert isinstance(_bidder(0.9, away=True).on_cfp(_cfp(1.0)), NoBid)  # charging: no bids at all


def test_the_reserve_counts_the_queued_jobs_too():
    b = _bidder(0.3)
    leg = 0.1 / drain_per_s(BAT, "drive")  # metres for 0.1 of a charge
    b.on_award(Award(sender="t", msg_id="a", order_id="o0", round=1, robot="r", job=JobSpec(job_id="q", at=(leg, 0.0))))
    # alone the new job (0.1 from the origin) would leave 0.2; after the queued one it is 0.2 -> 0.0
    assert isinstance(b.on_cfp(_cfp(2 * leg)), NoBid)
    assert isinstance(_bidder(0.3).on_cfp(_cfp(leg)), Bid)


def test_should_charge_only_idle_and_below_low():
    assert should_charge(BAT, 0.29, idle=True)
    assert not should_charge(BAT, 0.31, idle=True)
    assert not should_charge(BAT, 0.1, idle=False)
    assert not should_charge(BAT, None, idle=True)
    assert charger_order(CHARGERS, (5.0, 9.0)) == [2, 1, 0]
    assert charger_order(CHARGERS, (5.0, 9.0), home=(0.2, 10.1)) == [0, 2, 1]  # its own charger first
    assert charger_order(CHARGERS, (5.0, 9.0), home=(30.0, 0.0)) == [2, 1, 0]  # starts at none


def _executor(soc: float, jobs=()):
    bidder = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0),
                    next_id=nid)
    for k, job in enumerate(jobs):
        bidder.on_award(Award(sender="t", msg_id=f"a{k}", order_id="o", round=k + 1, robot="r", job=job))
    driver = ChargingDriver(DriverState(5.0, 9.0, "idle", 0.0, soc=soc))
    rc = Recharger(BAT, CHARGERS, driver, nid, on_moved=bidder.moved_to)
    return bidder, driver, Executor(bidder, driver, nid, recharger=rc), rc


def test_an_idle_robot_low_on_charge_goes_to_the_nearest_charger_tries_the_next_on_a_reject_and_comes_back():
    bidder, driver, ex, rc = _executor(0.2)
    ex.tick(0.0)
    assert driver.last.action == "goto" and (driver.last.x, driver.last.y) == CHARGERS[2] and rc.away
    driver.complete()
    ex.tick(0.1)
    assert driver.last.action == "charge"
    driver.reject(detail="charger 2 is occupied by r2")
    ex.tick(0.2)
    assert driver.last.action == "goto" and (driver.last.x, driver.last.y) == CHARGERS[1]
    # a contract arrives while it is away: held, not started
    job = JobSpec(job_id="j", at=(1.0, 1.0))
    bidder.on_award(Award(sender="t", msg_id="a", order_id="o", round=1, robot="r", job=job))
    assert bidder.robot.start == CHARGERS[2]  # it stood at the first (occupied) one
    driver.complete()
    ex.tick(0.3)
    assert driver.last.action == "charge" and ex.running is None
    assert bidder.robot.start == CHARGERS[1]  # its prices start at the charger now
    driver.complete()  # charged
    driver._state = DriverState(3.0, 10.0, "idle", 0.0, soc=1.0)
    ex.tick(0.4)
    assert not rc.away and rc.charges == 1
    assert ex.running is not None and ex.running.contract.job.job_id == "j"  # back to work
    assert driver.last.action == "goto" and (driver.last.x, driver.last.y) == (1.0, 1.0)


def test_no_charging_while_there_is_work_or_the_charge_is_fine():
    _, driver, ex, rc = _executor(0.2, jobs=[JobSpec(job_id="j", at=(1.0, 1.0))])
    ex.tick(0.0)
    assert not rc.away and driver.last.action == "goto" and driver.last.x == 1.0
    _, driver, ex, rc = _executor(0.5)
    ex.tick(0.0)
    assert not rc.away and driver.commands == []


def test_every_charger_refused_back_to_work_and_try_later():
    _, driver, ex, rc = _executor(0.2)
    ex.tick(0.0)
    for _ in CHARGERS:
        driver.reject()  # the goto refused (or the charge): next
        ex.tick(0.1)
    assert not rc.away and rc.retry_at == pytest.approx(0.1 + 5.0)
    n = len(driver.commands)
    ex.tick(1.0)
    assert len(driver.commands) == n  # not before the retry
    ex.tick(6.0)
    assert rc.away


def test_a_robot_refused_work_for_its_battery_goes_to_charge_even_above_low():
    bidder, driver, ex, rc = _executor(0.4)
    guard = BatteryGuard(BAT, lambda: 0.4, drive_speed=1.0, away=lambda: rc.away)
    bidder.battery, rc.guard = guard, guard
    ex.tick(0.0)
    assert not rc.away  # 0.4 is above low
    far = 0.35 / drain_per_s(BAT, "drive")
    assert isinstance(bidder.on_cfp(_cfp(far)), NoBid) and guard.starved
    ex.tick(0.1)
    assert rc.away and driver.last.action == "goto"
    driver.complete()
    ex.tick(0.2)
    driver.complete()  # charged
    ex.tick(0.3)
    assert not rc.away and not guard.starved


def test_the_arm_is_estimated_at_its_slowest_picks_and_places():
    from tendernet.agent.roles.battery import arm_s
    from tendernet.protocol.types import Stop

    job = JobSpec(job_id="j", at=(0.0, 0.0), service_s=5.0, pieces=2,
                  stops=[Stop(at=(1.0, 0.0), service_s=5.0, pieces=3), Stop(at=(2.0, 0.0), service_s=4.0)])
    assert arm_s(job) == 8.0 * (2 + 3) * 2  # five picked, five placed
    assert arm_s(JobSpec(job_id="p", at=(0.0, 0.0), service_s=100.0, pieces=1)) == 100.0


def test_the_estimate_adds_the_way_home_and_a_margin():
    from tendernet.agent.roles.battery import HOME_DETOUR, MARGIN

    job = JobSpec(job_id="j", at=(10.0, 0.0), service_s=0.0, pieces=0)
    bare = BatteryGuard(BAT, lambda: 1.0, drive_speed=1.0)
    home = BatteryGuard(BAT, lambda: 1.0, drive_speed=1.0, chargers=[(10.0, 20.0), (10.0, 40.0)])
    assert bare.estimate(10.0, [job]) == pytest.approx(MARGIN * 10.0 * drain_per_s(BAT, "drive"))
    assert home.estimate(10.0, [job]) == pytest.approx(MARGIN * (10.0 + 20.0 * HOME_DETOUR) * drain_per_s(BAT, "drive"))


def test_a_robot_starved_at_a_nearly_full_battery_does_not_charge():
    bidder, driver, ex, rc = _executor(0.97)
    guard = BatteryGuard(BAT, lambda: 0.97, drive_speed=1.0, away=lambda: rc.away)
    bidder.battery, rc.guard = guard, guard
    assert isinstance(bidder.on_cfp(_cfp(1.0 / drain_per_s(BAT, "drive"))), NoBid) and guard.starved
    ex.tick(0.0)
    assert not rc.away and driver.commands == []


def test_an_award_the_battery_cannot_finish_is_declined():
    from tendernet.protocol.messages import Confirm, Decline

    far = 0.15 / drain_per_s(BAT, "drive")
    job = JobSpec(job_id="j", at=(far, 0.0))
    low = _bidder(0.2).on_award(Award(sender="t", msg_id="a", order_id="o", round=1, robot="r", job=job))
    assert isinstance(low, Decline) and "battery" in low.reason
    ok = _bidder(0.9).on_award(Award(sender="t", msg_id="a", order_id="o", round=1, robot="r", job=job))
    assert isinstance(ok, Confirm)
