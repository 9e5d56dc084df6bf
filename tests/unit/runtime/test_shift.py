"""A shift's feed and report (agent/runtime/shift.py), on synthetic twin events."""

from __future__ import annotations

import pytest

from tendernet.agent.runtime.shift import OrderFeed, shift_report
from tendernet.protocol.messages import JobSpec
from tendernet.protocol.orders import Order, OrderLine
from tendernet.protocol.twinlog import TwinEvent


def order(oid: str, arrival: float, qty: int = 2) -> Order:
    return Order(id=oid, arrival_s=arrival, lines=[OrderLine(sku="G2R-1", qty=qty)])


def test_orders_due_together_are_tendered_as_one_pool():
    sent = []
    orders = [order("a", 0.0), order("b", 0.0), order("c", 0.0), order("d", 9.0)]
    feed = OrderFeed(orders, {o.id: [JobSpec(job_id=f"{o.id}.{k}", at=(0.0, 0.0)) for k in (1, 2)] for o in orders},
                     lambda oid, jobs: sent.append((oid, [j.job_id for j in jobs])))
    assert feed.pump(0.0) == 3 and feed.pump(9.0) == 1
    assert sent == [("batch00001", ["a.1", "a.2", "b.1", "b.2", "c.1", "c.2"]), ("d", ["d.1", "d.2"])]
    assert feed.fleet_order == {"a": "batch00001", "b": "batch00001", "c": "batch00001", "d": "d"}


def test_the_feed_submits_each_order_once_when_the_twin_clock_passes_its_arrival():
    sent = []
    orders = [order("b", 5.0), order("a", 0.0), order("c", 30.0)]
    feed = OrderFeed(orders, {o.id: [JobSpec(job_id=o.id, at=(0.0, 0.0))] for o in orders},
                     lambda oid, jobs: sent.append(oid))
    assert feed.pump(None) == 0 and sent == []  # no clock heard yet: nothing is due
    assert feed.pump(100.0) == 1 and sent == ["a"]  # the feed's start is the twin's 100 s
    assert feed.pump(104.9) == 0
    assert feed.pump(105.0) == 1 and feed.next_due() == 30.0
    assert feed.pump(200.0) == 1 and feed.done and sent == ["a", "b", "c"]
    assert feed.pump(300.0) == 0 and feed.submitted_at == {"a": 100.0, "b": 105.0, "c": 200.0}


def ev(t, robot, kind, cmd, job="", pieces=0, x=0.0, y=0.0):
    return TwinEvent(t=t, robot=robot, kind=kind, cmd_id=cmd, job_id=job, pieces=pieces, x=x, y=y)


def test_the_report_counts_deliveries_lead_times_pieces_and_time_spent():
    events = [
        ev(10, "R1", "goto", "c1", "o1"), ev(20, "R1", "arrived", "c1", "o1"),
        ev(20, "R1", "pick", "c2", "o1", 2, 1.0), ev(32, "R1", "done", "c2", "o1"),
        ev(32, "R1", "goto", "c3", "o1"), ev(40, "R1", "arrived", "c3", "o1"),
        ev(40, "R1", "place", "c4", "o1", 2, 5.0), ev(46, "R1", "done", "c4", "o1"),
        ev(12, "R2", "goto", "d1", "o2.1"), ev(14, "R2", "arrived", "d1", "o2.1"),
        ev(14, "R2", "pick", "d2", "o2.1", 3, 2.0), ev(30, "R2", "done", "d2", "o2.1"),
        ev(30, "R2", "place", "d3", "o2.1", 3, 6.0), ev(50, "R2", "done", "d3", "o2.1"),
        ev(33, "R1", "contact", "", ""),
    ]
    orders = [order("o1", 0.0), order("o2", 2.0, 3), order("o3", 5.0)]
    rep = shift_report(events, orders, {"o1": "o1", "o2.1": "o2", "o2.2": "o2", "o3": "o3"},
                       {"o1": 10.0, "o2": 12.0, "o3": 15.0}, ["R1", "R2"])
    assert rep.delivered == 1 and rep.lead_s == {"o1": 36.0}  # o2 lacks its second job; o3 never ran
    assert rep.undelivered == ["o2", "o3"]
    assert (rep.pieces_ordered, rep.pieces_picked, rep.pieces_placed, rep.picks_repeated) == (7, 5, 5, 0)
    assert rep.completion_s == 40.0  # first arrival (10) to last place (50)
    r1 = rep.utilisation["R1"]
    assert (r1.driving_s, r1.arm_s, r1.charging_s, r1.idle_s) == (18.0, 18.0, 0.0, 4.0)
    assert rep.contacts == 1 and rep.orders_per_hour == pytest.approx(1 / (40 / 3600))


def test_a_pick_done_twice_is_counted_as_repeated():
    events = [ev(1, "R1", "pick", "c1", "o1", 1, 1.0), ev(2, "R1", "done", "c1", "o1"),
              ev(3, "R1", "pick", "c9", "o1", 1, 1.0), ev(4, "R1", "done", "c9", "o1")]
    rep = shift_report(events, [order("o1", 0.0, 1)], {"o1": "o1"}, {"o1": 0.0}, ["R1"])
    assert rep.picks_repeated == 1 and rep.pieces_picked == 2


def test_an_order_no_tenderer_has_taken_is_sent_again_until_one_does():
    """A flood lost one order of 300 that no agent ever saw: the feed repeats it until taken."""
    sent = []
    feed = OrderFeed([order("a", 0.0), order("b", 0.0), order("c", 5.0)],
                     {o: [JobSpec(job_id=o, at=(0.0, 0.0))] for o in "abc"}, lambda oid, jobs: sent.append(oid))
    feed.pump(0.0, wall=100.0)
    taken: set[str] = set()
    assert feed.resend(taken.__contains__, wall=100.5) == 0  # not yet due again
    assert feed.resend(taken.__contains__, wall=101.0) == 1 and sent == ["batch00001", "batch00001"]
    taken.add("batch00001")
    assert feed.resend(taken.__contains__, wall=105.0) == 0 and feed.unacknowledged == []
    feed.pump(5.0, wall=106.0)
    assert feed.resend(taken.__contains__, wall=107.5) == 1 and feed.unacknowledged == ["c"]
    assert sent == ["batch00001", "batch00001", "c", "c"]
