"""Orders -> pick-by-order jobs: the internal route, the dwell, splitting, requirements (formula (4))."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tendernet.agent.planner import plan_instance, problem_from_instance
from tendernet.agent.warehouse.catalogue import WarehouseError, load_catalogue
from tendernet.agent.warehouse.experiment import PAPER_ROBOTS, completion_times
from tendernet.agent.warehouse.generate import generate_orders
from tendernet.agent.warehouse.jobs import (
    Limits,
    fleet_limits,
    lower_bound,
    order_jobs,
    orders_instance,
    orders_jobs,
)
from tendernet.agent.warehouse.route import EXACT_MAX, best_route, route_length
from tendernet.agent.warehouse.storage import classified_storage
from tendernet.protocol.instance import Plan, Robot, decode_instance, encode
from tendernet.protocol.orders import Order, OrderLine
from tendernet.sim2d.layout import load_layout


@pytest.fixture(scope="module")
def cat():
    return load_catalogue()


@pytest.fixture(scope="module")
def storage(cat):
    return classified_storage(cat)


def _order(*lines: tuple[str, int], oid: str = "o1") -> Order:
    return Order(id=oid, lines=[OrderLine(sku=s, qty=q) for s, q in lines])


SIX = (("G3PE-215B-DC12-24", 2), ("E2E-X5ME1", 1), ("S8VK-G48024", 1), ("E5CC-RX2ASM-800", 3),
       ("D4N-1120", 1), ("MY4N-GS-DC24", 2))


# --- the route ------------------------------------------------------------------------

@pytest.mark.parametrize("seed", range(6))
def test_the_route_is_the_shortest_path_ending_at_a_station(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 8))
    pts = rng.random((n + 3, 2)) * 20
    dist = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    dist[0, 1] += 3.0  # asymmetric too: the route reads dist[from, to]
    picks, ends = list(range(n)), [n, n + 1, n + 2]
    seq, end, length = best_route(dist, picks, ends)
    brute = min((route_length(dist, p, e), p, e) for p in itertools.permutations(picks) for e in ends)
    assert sorted(seq) == picks and end in ends
    assert length == pytest.approx(brute[0]) and route_length(dist, seq, end) == pytest.approx(length)


def test_a_route_over_the_exact_limit_is_still_a_visit_of_every_point():
    rng = np.random.default_rng(1)
    pts = rng.random((EXACT_MAX + 6, 2)) * 20
    dist = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(-1))
    picks = list(range(EXACT_MAX + 4))
    seq, end, length = best_route(dist, picks, [EXACT_MAX + 4, EXACT_MAX + 5])
    assert sorted(seq) == picks and route_length(dist, seq, end) == pytest.approx(length)
    nn = route_length(dist, picks, end)  # in index order: 2-opt must do better than that
    assert length < nn


# --- one job per order ------------------------------------------------------------------

def test_an_order_is_one_job_visiting_its_pick_points_then_the_picking_area(cat, storage):
    (job,) = order_jobs(_order(*SIX), cat, storage)
    t = job.task
    points = [t.at] + [s.at for s in t.stops[:-1]]
    assert sorted(points) == sorted(storage.slots[s].at for s, _ in SIX)  # every pick point once
    zone = load_layout("paper-warehouse").zone("picking")
    end = t.stops[-1].at
    assert end in storage.stations and zone.min[0] <= end[0] <= zone.max[0] and zone.min[1] <= end[1] <= zone.max[1]
    # the internal route is the shortest over the layout's travel costs
    rows = [storage.row[s] for s, _ in SIX]
    brute = min(route_length(storage.dist, p, e) for p in itertools.permutations(rows)
                for e in storage.station_rows())
    order_rows = [storage.row[next(s for s in storage.slots if storage.slots[s].at == p)] for p in points]
    assert job.route_m == pytest.approx(brute)
    assert route_length(storage.dist, order_rows, storage.row_of_station(end)) == pytest.approx(brute)


def test_the_dwell_is_pieces_times_pick_time_plus_the_place_time(cat, storage):
    (job,) = order_jobs(_order(*SIX), cat, storage)
    t, skus = job.task, cat.sku_map()
    pieces = sum(q for _, q in SIX)
    want = sum(q * skus[s].pick_s for s, q in SIX) + pieces * cat.place_s_per_piece
    assert t.service_s + sum(s.service_s for s in t.stops) == pytest.approx(want) == pytest.approx(job.dwell_s)
    assert t.stops[-1].pieces == pieces and t.stops[-1].service_s == pytest.approx(pieces * cat.place_s_per_piece)
    first = next(s for s in storage.slots if storage.slots[s].at == t.at)
    qty = dict(SIX)
    assert t.service_s == pytest.approx(qty[first] * skus[first].pick_s)
    for stop in t.stops[:-1]:
        sku = next(s for s in storage.slots if storage.slots[s].at == stop.at)
        assert stop.pieces == qty[sku] and stop.service_s == pytest.approx(qty[sku] * skus[sku].pick_s)


def test_a_job_requires_an_arm_and_what_its_goods_weigh_and_fill(cat, storage):
    (job,) = order_jobs(_order(*SIX), cat, storage)
    skus = cat.sku_map()
    assert job.task.requires["pick"] == 1
    assert job.task.requires["payload_kg"] == pytest.approx(sum(q * skus[s].mass_kg for s, q in SIX))
    assert job.task.requires["tote_l"] == pytest.approx(sum(q * skus[s].volume_l for s, q in SIX))


# --- splitting ------------------------------------------------------------------------

@pytest.mark.parametrize("limits", [Limits(payload_kg=4.0), Limits(tote_l=2.0), Limits(max_picks=2),
                                    Limits(payload_kg=5.0, tote_l=3.0)])
def test_an_order_beyond_a_robot_s_limits_is_split_and_nothing_is_lost(cat, storage, limits):
    order = _order(*SIX, oid="big")
    jobs = order_jobs(order, cat, storage, limits)
    assert len(jobs) > 1
    assert [j.task.id for j in jobs] == [f"big.{k + 1}" for k in range(len(jobs))]
    skus = cat.sku_map()
    at_sku = {slot.at: s for s, slot in storage.slots.items()}
    picked: dict[str, int] = {}
    for j in jobs:
        t = j.task
        firsts = [(t.at, round(t.service_s / skus[at_sku[t.at]].pick_s))] + [(s.at, s.pieces) for s in t.stops[:-1]]
        assert len(firsts) <= limits.max_picks
        for at, n in firsts:
            picked[at_sku[at]] = picked.get(at_sku[at], 0) + n
        assert j.mass_kg <= limits.payload_kg + 1e-9 and j.volume_l <= limits.tote_l + 1e-9
        assert t.requires["payload_kg"] == pytest.approx(j.mass_kg)
        assert t.requires["tote_l"] == pytest.approx(j.volume_l)
        assert t.stops[-1].pieces == j.pieces and t.stops[-1].at in storage.stations
    assert picked == dict(SIX)  # every ordered piece in exactly one job


def test_without_limits_the_same_order_is_not_split(cat, storage):
    assert len(order_jobs(_order(*SIX), cat, storage)) == 1
    assert len(order_jobs(_order(*SIX), cat, storage, Limits(payload_kg=30, tote_l=8))) == 1


def test_a_piece_no_robot_can_carry_is_one_line(cat, storage):
    with pytest.raises(WarehouseError, match=r"S8VK-G48024 .*exceeds"):
        order_jobs(_order(("S8VK-G48024", 1)), cat, storage, Limits(payload_kg=3.0))


def test_the_fleet_limits_are_the_smallest_robot_s(cat):
    caps = [{"payload_kg": 30, "tote_l": 8}, {"payload_kg": 20, "tote_l": 12}, {"move": 1}]
    assert fleet_limits(caps) == Limits(payload_kg=20, tote_l=8)
    with pytest.raises(WarehouseError, match="tote_l"):
        fleet_limits([{"payload_kg": 30}])


def test_only_robots_whose_capabilities_cover_a_job_may_bid_for_it(cat, storage):
    """Formula (4): the small robot's tote takes the small job, not the big one."""
    small = _order(("E2E-X5ME1", 1), oid="small")
    big = _order(*SIX, oid="big")
    jobs = orders_jobs([small, big], cat, storage)
    robots = [Robot(id="big-tote", start=(16.5, 39.5), speed=1.5, capabilities={"pick": 1, "payload_kg": 30,
                                                                                "tote_l": 8}),
              Robot(id="small-tote", start=(19.5, 39.5), speed=1.5, capabilities={"pick": 1, "payload_kg": 30,
                                                                                  "tote_l": 0.5}),
              Robot(id="no-arm", start=(16.5, 42.5), speed=1.5, capabilities={"payload_kg": 30, "tote_l": 8})]
    inst = orders_instance("t", robots, jobs, storage)
    mask = problem_from_instance(inst).capable
    assert mask.tolist() == [[True, True], [True, False], [False, False]]


def test_the_instance_round_trips_and_names_its_layout(cat, storage):
    orders = generate_orders(cat, 12, np.random.default_rng(2))
    jobs = orders_jobs(orders, cat, storage, fleet_limits([r.capabilities for r in PAPER_ROBOTS]))
    inst = orders_instance("wh", list(PAPER_ROBOTS), jobs, storage)
    assert inst.layout == "paper-warehouse" and decode_instance(encode(inst)) == inst
    assert {j.order for j in jobs} == {o.id for o in orders}


def test_arrivals_become_waves_when_asked(cat, storage):
    orders = [Order(id=f"o{k}", arrival_s=t, lines=[OrderLine(sku="E2E-X5ME1")]) for k, t in
              enumerate([0.0, 59.0, 61.0, 250.0])]
    assert [j.task.wave for j in orders_jobs(orders, cat, storage, wave_s=60.0)] == [0, 0, 1, 4]
    assert [j.task.wave for j in orders_jobs(orders, cat, storage)] == [0, 0, 0, 0]


# --- completion time and the lower bound (Figure 13) ------------------------------------

def test_completion_time_follows_the_job_semantics(cat, storage):
    (job,) = order_jobs(_order(*SIX), cat, storage)
    robot = PAPER_ROBOTS[0]
    inst = orders_instance("one", [robot], [job], storage)
    plan = Plan(instance="one", method="x", seed=0, routes={robot.id: [job.task.id]}, unassigned=[],
                total_distance=0, makespan=0, per_robot_distance={})
    from tendernet.agent.costs import travel_costs

    approach = travel_costs("euclidean", "paper-warehouse")(np.array([robot.start, job.task.at]))[0, 1]
    # the approach empty, the job's internal route carrying its goods (Table 7's loaded speed)
    assert robot.speed_loaded == 1.0
    want = approach / robot.speed + job.route_m / robot.speed_loaded + job.dwell_s
    assert completion_times(plan, inst, [job])[robot.id] == pytest.approx(want)
    assert lower_bound([job], 1, robot.speed_loaded) == pytest.approx(job.route_m / robot.speed_loaded + job.dwell_s)
    # and the planner's own makespan is that completion time (it prices loaded legs too)
    planned, _, _ = plan_instance(inst, "aga-cnp", seed=0)
    assert planned.makespan_s == pytest.approx(want, rel=1e-6)


def test_no_plan_beats_the_lower_bound(cat, storage):
    orders = generate_orders(cat, 10, np.random.default_rng(4))
    jobs = orders_jobs(orders, cat, storage)
    inst = orders_instance("lb", list(PAPER_ROBOTS), jobs, storage)
    bound = lower_bound(jobs, len(PAPER_ROBOTS), 1.5)
    assert bound >= sum(j.dwell_s for j in jobs) / 4
    for method in ("auction", "cnp"):
        plan, _, _ = plan_instance(inst, method, 0)
        assert max(completion_times(plan, inst, jobs).values()) >= bound


def test_an_order_with_more_pick_points_than_a_job_carries_is_split_within_the_wire_s_stops(cat, storage):
    """40 models: two jobs of at most 32 pick points, each with at most MAX_STOPS stops, so each can be ordered."""
    from tendernet.protocol.types import MAX_STOPS

    order = _order(*[(s.id, 1) for s in cat.skus[:40]], oid="wide")
    jobs = order_jobs(order, cat, storage)
    assert len(jobs) == 2 and sum(j.pieces for j in jobs) == 40
    assert all(len(j.task.stops) <= MAX_STOPS for j in jobs)
    inst = orders_instance("wide", list(PAPER_ROBOTS), jobs, storage)
    assert decode_instance(encode(inst)) == inst
