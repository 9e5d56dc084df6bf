"""`top` follows customer orders, not only the fleet's batches (issue 11): a feeder names each
job's customer order (JobSpec.customer) and the watcher derives their stages and lead times."""

from __future__ import annotations

from tendernet.agent.runtime.watch import FleetWatch
from tendernet.protocol.messages import Contracts, DriveState, HeldContract, JobSpec, Order, OrderState

BATCH = "batch00001"
# two customer orders in one fleet order: c1 split into two jobs, c2 one job
JOBS = [JobSpec(job_id="c1.1", at=(0.0, 0.0), customer="c1"), JobSpec(job_id="c1.2", at=(1.0, 0.0), customer="c1"),
        JobSpec(job_id="c2", at=(2.0, 0.0), customer="c2")]


def held(job: JobSpec, done: bool = False) -> HeldContract:
    return HeldContract(order_id=BATCH, job=job, tenderer="R1", done=done)


def contracts(robot: str, *items: HeldContract, executing: int = 0) -> Contracts:
    return Contracts(sender=robot, msg_id="m", robot=robot, contracts=list(items), executing=executing)


def state(assigned: dict[str, str], pool: list[str] = ()) -> dict[str, OrderState]:
    return {BATCH: OrderState(sender="R1", msg_id="s", order_id=BATCH, tenderer="R1", assigned=assigned,
                              pool=list(pool))}


def _clock(w: FleetWatch, t: float) -> None:
    w.body(DriveState(sender="twin", msg_id="b", robot="R1", t=t, x=0.0, y=0.0))


def customers(w: FleetWatch, t: float, cs: dict, st: dict) -> dict[str, tuple[str, int, int, float | None]]:
    _clock(w, t)
    snap = w.snapshot(t, {"R1", "R2"}, {}, cs, st, twin_live=True)
    return {o.order_id: (o.stage, o.jobs, o.done, o.lead_s) for o in snap.customers}


def test_customer_orders_in_one_batch_move_through_their_stages_on_their_own_jobs():
    w = FleetWatch(["R1", "R2"])
    _clock(w, 100.0)
    w.order(Order(sender="ops", msg_id="o", order_id=BATCH, jobs=JOBS))  # the feeder's submission
    assert customers(w, 101.0, {}, state({}, pool=["c1.1", "c1.2", "c2"])) == {
        "c1": ("accepted", 2, 0, None), "c2": ("accepted", 1, 0, None)}
    st = state({"c1.1": "R1", "c1.2": "R1", "c2": "R2"})
    cs = {"R1": contracts("R1", held(JOBS[0]), held(JOBS[1])), "R2": contracts("R2", held(JOBS[2]), executing=1)}
    assert customers(w, 102.0, cs, st) == {"c1": ("allocated", 2, 0, None), "c2": ("picking", 1, 0, None)}
    cs = {"R1": contracts("R1", held(JOBS[0], done=True), held(JOBS[1]), executing=1),
          "R2": contracts("R2", held(JOBS[2], done=True))}
    assert customers(w, 130.0, cs, st) == {"c1": ("picking", 2, 1, None), "c2": ("delivered", 1, 1, 30.0)}
    cs["R1"] = contracts("R1", held(JOBS[0], done=True), held(JOBS[1], done=True))
    snap_rows = customers(w, 160.0, cs, st)
    assert snap_rows == {"c1": ("delivered", 2, 2, 60.0), "c2": ("delivered", 1, 1, 30.0)}
    # the robots forget done jobs and the tenderer stops repeating: still delivered
    assert customers(w, 200.0, {}, {}) == snap_rows
    snap = w.snapshot(200.0, {"R1"}, {}, {}, {}, twin_live=True)
    assert snap.customer_stages == {"delivered": 2} and snap.customer_lead_max_s == 60.0
    assert [o.order_id for o in snap.orders] == [BATCH]  # the fleet's own order is still there


def test_a_watcher_started_late_learns_customer_orders_from_the_contracts():
    w = FleetWatch(["R1"])
    cs = {"R1": contracts("R1", held(JOBS[2]), executing=1)}
    assert customers(w, 5.0, cs, state({"c2": "R1"})) == {"c2": ("picking", 1, 0, None)}


def test_fleet_orders_without_customers_show_none():
    w = FleetWatch(["R1"])
    plain = JobSpec(job_id="j", at=(0.0, 0.0))
    cs = {"R1": contracts("R1", HeldContract(order_id="o", job=plain, tenderer="R1"))}
    assert customers(w, 1.0, cs, {}) == {}
