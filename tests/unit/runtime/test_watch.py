"""`tendernet top`'s bookkeeping (agent/runtime/watch.py): stages, lead times, rates, bounds."""

from __future__ import annotations

from tendernet.agent.runtime import watch as watch_mod
from tendernet.agent.runtime.watch import FleetWatch
from tendernet.protocol import keys
from tendernet.protocol.messages import Capabilities, Contracts, DriveState, HeldContract, JobSpec, OrderState

F = "w"


def held(order: str, job: str, done: bool = False) -> HeldContract:
    return HeldContract(order_id=order, job=JobSpec(job_id=job, at=(0.0, 0.0)), tenderer="R1", done=done)


def contracts(robot: str, *items: HeldContract, executing: int = 0) -> Contracts:
    return Contracts(sender=robot, msg_id="m", robot=robot, contracts=list(items), executing=executing,
                     credit={"move": 5.0})


def state(order: str, assigned: dict[str, str], pool: list[str] = (), pending: dict[str, str] | None = None
          ) -> OrderState:
    return OrderState(sender="R1", msg_id="s", order_id=order, tenderer="R1", assigned=assigned, pool=list(pool),
                      pending=pending or {})


def stages(w: FleetWatch, t: float, cs: dict, states: dict) -> dict[str, str]:
    snap = w.snapshot(t, {"R1", "R2"}, {}, cs, states)
    return {o.order_id: o.stage for o in snap.orders}


def test_an_order_moves_through_accepted_allocated_picking_delivered_and_its_lead_time_is_measured():
    w = FleetWatch(["R1", "R2"])
    st = {"o": state("o", {}, pool=["a", "b"])}
    assert stages(w, 10.0, {}, st) == {"o": "accepted"}
    st = {"o": state("o", {"a": "R1", "b": "R2"})}
    cs = {"R1": contracts("R1", held("o", "a")), "R2": contracts("R2", held("o", "b"))}
    assert stages(w, 11.0, cs, st) == {"o": "allocated"}
    cs["R1"] = contracts("R1", held("o", "a"), executing=1)
    assert stages(w, 12.0, cs, st) == {"o": "picking"}
    cs = {"R1": contracts("R1", held("o", "a", done=True)), "R2": contracts("R2", held("o", "b"), executing=1)}
    assert stages(w, 13.0, cs, st) == {"o": "picking"}
    cs["R2"] = contracts("R2", held("o", "b", done=True))
    snap = w.snapshot(14.5, {"R1", "R2"}, {}, cs, st)
    (row,) = snap.orders
    assert (row.stage, row.jobs, row.done, row.lead_s) == ("delivered", 2, 2, 4.5)
    assert snap.stages == {"delivered": 1} and snap.lead_p50_s == 4.5
    # the robots prune their history and the tenderer stops repeating: it stays delivered
    snap = w.snapshot(20.0, {"R1", "R2"}, {}, {}, {})
    assert [(o.order_id, o.stage, o.lead_s) for o in snap.orders] == [("o", "delivered", 4.5)]


def test_a_pending_award_is_not_allocated_yet():
    w = FleetWatch(["R1"])
    assert stages(w, 0.0, {}, {"o": state("o", {}, pending={"a": "R1"})}) == {"o": "accepted"}


def test_robot_rows_come_from_the_twin_when_it_is_live_and_a_down_robot_says_so():
    w = FleetWatch(["R1", "R2"])
    w.body(DriveState(sender="twin", msg_id="d", robot="R1", t=42.0, x=1.0, y=2.0, mode="dwell"))
    w.body(DriveState(sender="twin", msg_id="d", robot="ghost", t=99.0, x=1.0, y=2.0, mode="dwell"))  # not ours
    cs = {"R1": contracts("R1", held("o", "a"), held("o", "b"), executing=1)}
    caps = {"R1": Capabilities(sender="R1", msg_id="c", robot="R1", capabilities={}, speed=1.0, position=(0, 0))}
    snap = w.snapshot(0.0, {"R1"}, caps, cs, {}, twin_live=True)
    r1, r2 = snap.robots
    assert (r1.state, r1.current, r1.queue, r1.done) == ("arm", "o/a", 2, 0)
    assert r2.state == "down" and not r2.live
    assert snap.clock == 42.0 and snap.clock_name == "sim s"  # the ghost's 99 s is not counted
    assert w.snapshot(0.0, {"R1"}, caps, cs, {}, twin_live=False).robots[0].state == "executing"


def test_rates_are_per_channel_from_the_key_and_bounded_to_the_known_channels():
    w = FleetWatch(["R1"])
    for k in range(10):
        w.count(keys.inbox(F, "R1", "R2"), 100.0 + k * 0.1)
        w.count(keys.caps(F, "R1"), 100.0 + k * 0.1)
    for k in range(1000):
        w.count(f"tn/{F}/from/x/invented{k}", 100.5)  # a flood of made-up channels: one bucket
    rates = w.rates(101.0)
    assert set(rates) == {"to", "caps", "?"}
    assert rates["to"] == rates["caps"] == 10.0  # 10 in the 1 s this watch has been looking
    assert w.rates(100.0 + watch_mod.RATE_WINDOW_S + 5)  == {}  # old seconds fall out


def test_remembered_orders_are_bounded(monkeypatch):
    monkeypatch.setattr(watch_mod, "MAX_ORDERS", 5)
    w = FleetWatch(["R1"])
    for k in range(20):
        w.snapshot(float(k), {"R1"}, {}, {}, {f"o{k}": state(f"o{k}", {}, pool=["a"])})
    assert len(w._orders) == 5
