"""Every peer forgets a finished order soon after it finished, not only its tenderer (issue 8, bounded).

Before: a peer that did not tender an order kept its copy for ``ORDER_RETENTION_S`` (600 s)
after it last heard of it, whatever became of it; a shift of orders arriving every few
seconds kept hundreds of finished orders at every peer, the creep the soak bench measured.
"""

from __future__ import annotations

from tendernet.agent.runtime.orderbook import FINISHED_RETENTION_S, ORDER_RETENTION_S
from tests.unit.runtime.test_agent_loop import Rig, six_jobs


def test_a_finished_order_is_forgotten_by_every_peer_after_the_finished_retention():
    rig = Rig(drivers=True)
    for _ in range(5):
        rig.sweep()
    rig.submit(six_jobs())
    everything = {f"j{k}" for k in range(6)}

    def done() -> bool:
        rig.finish_commands()
        tender = rig.tender("o1")
        return tender is not None and tender.completed == everything

    rig.run_until(done, max_s=120)
    rig.orders.clear()  # the feeder stops repeating it
    # well past the finished retention, well before the 600 s kept for an order in progress
    assert FINISHED_RETENTION_S * 2 + 10 < ORDER_RETENTION_S
    t_end = rig.clock() + FINISHED_RETENTION_S * 2 + 10
    while rig.clock() < t_end:
        rig.sweep(0.5)
    kept = {r: sorted(a.book.orders) for r, a in rig.agents.items() if a.book.orders}
    assert not kept, f"finished order still kept by {kept}"
    assert all("o1" in a.book.forgotten for a in rig.agents.values())  # and never accepted again
    # nor its completed contracts, resent in every Contracts answer, nor the awards' numbers
    told = {r: [h.job.job_id for h in a.bidder.contracts().contracts] for r, a in rig.agents.items()}
    assert not any(told.values()), f"completed contracts of a forgotten order still told: {told}"
    assert not any(rec.award_seq for a in rig.agents.values() for rec in a.book.records.values())


def test_an_order_in_progress_is_kept_by_the_peers():
    rig = Rig(drivers=True)  # nobody completes the drivers' commands: the order stays open
    for _ in range(5):
        rig.sweep()
    rig.submit(six_jobs())
    rig.run_until(lambda: rig.allocated_once("o1"), max_s=60)
    t_end = rig.clock() + FINISHED_RETENTION_S * 2 + 10
    while rig.clock() < t_end:
        rig.sweep(0.5)
    assert all("o1" in a.book.orders for a in rig.agents.values())
