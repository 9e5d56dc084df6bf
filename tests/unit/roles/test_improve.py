"""plan_transfers: the tenderer's improvement step on small hand-made fleets."""

from __future__ import annotations

import numpy as np

from tendernet.agent.planning.distance import distance_matrix
from tendernet.agent.planning.route import route_cost
from tendernet.agent.roles.improve import plan_transfers
from tendernet.protocol.messages import Capabilities, Contracts, HeldContract, JobSpec

START = {"a": (0.0, 0.0), "b": (10.0, 0.0)}
NEAR_A = [JobSpec(job_id=f"a{k}", at=(0.0, float(k + 1))) for k in range(2)]
NEAR_B = [JobSpec(job_id=f"b{k}", at=(10.0, float(k + 1))) for k in range(2)]


def caps(starts: dict[str, tuple[float, float]] = START) -> dict[str, Capabilities]:
    return {r: Capabilities(sender=r, msg_id="c", robot=r, capabilities={"move": 1}, speed=1.0, position=p)
            for r, p in starts.items()}


def lists(held: dict[str, list[JobSpec]], order: str = "o", executing: dict[str, int] | None = None,
          done: dict[str, list[JobSpec]] | None = None) -> dict[str, Contracts]:
    ex, done = executing or {}, done or {}
    return {r: Contracts(sender=r, msg_id="l", robot=r, executing=ex.get(r, 0),
                         contracts=[HeldContract(order_id=order, job=j, tenderer="t", done=True)
                                    for j in done.get(r, [])]
                         + [HeldContract(order_id=order, job=j, tenderer="t") for j in held.get(r, [])])
            for r in held}


def total(held: dict[str, list[JobSpec]]) -> float:
    out = 0.0
    for r, jobs in held.items():
        pts = np.array([START[r], *[j.at for j in jobs]])
        out += route_cost(distance_matrix(pts), 0, np.arange(1, len(pts)))
    return out


def apply(held: dict[str, list[JobSpec]], transfers) -> dict[str, list[JobSpec]]:
    out = {r: list(js) for r, js in held.items()}
    for job_id, old, new in transfers:
        job = next(j for j in out[old] if j.job_id == job_id)
        out[old].remove(job)
        out[new].append(job)
    return out


def test_one_robot_holding_everything_gives_the_far_jobs_away():
    held = {"a": [*NEAR_B, *NEAR_A], "b": []}
    transfers = plan_transfers("o", caps(), lists(held), "euclidean", np.random.default_rng(0))
    assert sorted(transfers) == [("b0", "a", "b"), ("b1", "a", "b")]
    after = apply(held, transfers)
    assert total(after) < total(held) - 10  # 20 of travel saved, give or take the order


def test_a_fleet_that_is_already_good_proposes_nothing():
    held = {"a": list(NEAR_A), "b": list(NEAR_B)}
    assert plan_transfers("o", caps(), lists(held), "euclidean", np.random.default_rng(0)) == []


def test_another_order_s_jobs_never_move():
    held = {"a": [*NEAR_B, *NEAR_A], "b": []}
    assert plan_transfers("p", caps(), lists(held, order="o"), "euclidean", np.random.default_rng(0)) == []
    mixed = lists(held)
    mixed["b"] = Contracts(sender="b", msg_id="l", robot="b",
                           contracts=[HeldContract(order_id="other", job=JobSpec(job_id="x", at=(9.0, 0.0)),
                                                   tenderer="u")])
    assert plan_transfers("o", caps(), mixed, "euclidean", np.random.default_rng(0)) == []


def test_completed_contracts_are_history_and_ignored():
    held = {"a": [*NEAR_B, *NEAR_A], "b": []}
    done = {"b": [JobSpec(job_id="old", at=(0.0, 0.5))]}  # were it open, it would obviously go to a
    transfers = plan_transfers("o", caps(), lists(held, done=done), "euclidean", np.random.default_rng(0))
    assert sorted(transfers) == [("b0", "a", "b"), ("b1", "a", "b")]


def test_an_executing_head_never_moves():
    # a is driving to h (next to b) and holds two jobs next to c, which is idle
    starts = {"a": (0.0, 0.0), "b": (10.0, 0.0), "c": (0.0, 5.0)}
    h = JobSpec(job_id="h", at=(10.0, 1.0))
    near_c = [JobSpec(job_id=f"c{k}", at=(0.0, 5.0 + k + 1)) for k in range(2)]
    held = {"a": [h, *near_c], "b": [], "c": []}
    free = plan_transfers("o", caps(starts), lists(held), "euclidean", np.random.default_rng(0))
    assert ("h", "a", "b") in free  # were it not executing, it would move
    busy = plan_transfers("o", caps(starts), lists(held, executing={"a": 1}), "euclidean", np.random.default_rng(0))
    assert sorted(busy) == [("c0", "a", "c"), ("c1", "a", "c")]  # the rest still moves; h stays with a
