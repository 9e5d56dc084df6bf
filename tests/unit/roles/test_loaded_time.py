"""Plan and execution agree on a job's time (issue 11): its internal route is priced at the
loaded speed, and the twin's arm dwells the time the job gives.

A pick-by-order job carries its goods from its first pick to its place, and the twin
drives those legs at the loaded speed (Table 7: 1.0 against 1.5 m/s); the planner used to
price them at the no-load speed, and the twin drew 5-8 s per placed piece where the job
says 3.  Each check below failed on the code before.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tendernet.agent.planning.jobs import loaded_factor
from tendernet.agent.roles.bidder import Bidder, RobotSpec
from tendernet.agent.roles.executor import Executor
from tendernet.agent.roles.improve import transfer_search
from tendernet.agent.roles.jobsteps import job_steps
from tendernet.protocol.messages import Award, Bid, CallForBids, Capabilities, Contracts, HeldContract, JobSpec
from tendernet.protocol.types import Stop
from tendernet.sim2d.layout import load_layout
from tendernet.sim2d.world import RobotSpec as BodySpec
from tendernet.sim2d.world import World
from tests.fakes import FakeDriver

_ids = itertools.count()


def nid() -> str:
    return f"m{next(_ids)}"


# pick at (2, 0), pick 2 more at (2, 3), place all 3 at (0, 3): internal route 3 + 2 = 5 m
ORDER = JobSpec(job_id="o1", kind="pick", at=(2.0, 0.0), service_s=5.0, pieces=1,
                stops=[Stop(at=(2.0, 3.0), service_s=10.0, pieces=2), Stop(at=(0.0, 3.0), service_s=9.0)])


def test_the_loaded_factor_is_the_extra_seconds_per_metre_carrying_goods():
    assert loaded_factor(1.5, 1.0) == pytest.approx(1.0 - 1.0 / 1.5)
    assert loaded_factor(1.5, None) == pytest.approx(1.0 - 1.0 / 1.5)  # Table 7's 2/3 by default
    assert loaded_factor(1.0, 1.0) == 0.0


def test_a_bid_prices_the_jobs_internal_route_at_the_robots_loaded_speed():
    b = Bidder(RobotSpec("r", (0.0, 0.0), 1.5, {"move": 1}, speed_loaded=0.5), "euclidean",
               np.random.default_rng(0), next_id=nid, objective="makespan")
    bid = b.on_cfp(CallForBids(sender="t", msg_id=nid(), order_id="o", round=1, tenderer="t", pool=[ORDER]))
    assert isinstance(bid, Bid)
    assert bid.completion_s == pytest.approx(2.0 / 1.5 + 5.0 / 0.5 + 24.0)


def test_the_improvement_step_counts_the_loaded_time_of_every_job():
    caps = {r: Capabilities(sender=r, msg_id=nid(), robot=r, capabilities={"move": 1}, speed=1.5,
                            speed_loaded=1.0, position=(0.0, 0.0)) for r in ("a", "b")}
    point = JobSpec(job_id="p", at=(5.0, 5.0), service_s=1.0)
    held = [HeldContract(order_id="o", job=ORDER, tenderer="a"), HeldContract(order_id="o", job=point, tenderer="a")]
    contracts = {"a": Contracts(sender="a", msg_id=nid(), robot="a", contracts=held),
                 "b": Contracts(sender="b", msg_id=nid(), robot="b", contracts=[])}
    s = transfer_search("o", caps, contracts, "euclidean", objective="makespan")
    assert s is not None and s.service is not None
    # the order job: its 24 s of arm plus 5 m at 1/1.0 - 1/1.5 s/m; the point job: its dwell only
    assert s.service.tolist() == pytest.approx([24.0 + 5.0 * (1.0 - 1.0 / 1.5), 1.0])


def test_every_arm_step_carries_the_time_the_job_gives_it():
    steps = [s for s in job_steps(ORDER) if s.action != "goto"]
    assert [(s.action, s.pieces, s.dwell_s) for s in steps] == [("pick", 1, 5.0), ("pick", 2, 10.0),
                                                                 ("place", 3, 9.0)]
    # a job that says nothing (0) leaves the body its own arm time
    (_goto, pick) = job_steps(JobSpec(job_id="q", kind="pick", at=(1.0, 1.0), pieces=2))
    assert pick.dwell_s is None


class TimedFake(FakeDriver):
    """A fake driver whose arm takes the time it is told, as the twin's does (``base.TimedArm``)."""

    def __init__(self) -> None:
        super().__init__()
        self.dwells: list[float | None] = []

    def timed_arm(self) -> bool:
        return True

    def pick(self, pieces: int, cmd_id: str, job_id: str = "", dwell_s: float | None = None) -> None:
        self.dwells.append(dwell_s)
        super().pick(pieces, cmd_id, job_id)

    def place(self, pieces: int, cmd_id: str, job_id: str = "", dwell_s: float | None = None) -> None:
        self.dwells.append(dwell_s)
        super().place(pieces, cmd_id, job_id)


def test_the_executor_tells_a_timed_arm_the_time_the_job_gives():
    driver = TimedFake()
    bidder = Bidder(RobotSpec("r", (0.0, 0.0), 1.0, {"move": 1}), "euclidean", np.random.default_rng(0),
                    next_id=nid)
    bidder.on_award(Award(sender="t", msg_id=nid(), order_id="o", round=1, robot="r", job=ORDER))
    ex = Executor(bidder, driver, nid)
    ex.tick(0.0)
    for k in range(6):
        driver.complete()
        ex.tick(k + 1.0)
    assert driver.dwells == [5.0, 10.0, 9.0]


def test_the_twin_dwells_the_time_a_command_gives():
    world = World(load_layout("open"), [BodySpec("r", (0.0, 0.0))], seed=1)
    assert world.work("r", "pick", 3, "p", dwell_s=4.5) == 4.5
    world.run_until_idle()
    done = [e for e in world.events if e.kind == "done"][-1]
    assert done.t == pytest.approx(4.5, abs=0.051)  # stamped to one physics step
    assert 5.0 <= world.work("r", "place", 1, "q") <= 8.0  # none given: the seeded 5-8 s per piece
