"""``tendernet top``: a live terminal view of a running fleet, refreshing in place.

It joins the fleet as a peer (like ``status``), reads what every peer may read (the
robots' announcements and contracts, the tenderers' order states, the twin's bodies and
clock) and counts the messages that flow, by channel.  The bookkeeping is
:mod:`tendernet.agent.runtime.watch`; this module only draws it.
"""

from __future__ import annotations

import time
from typing import Annotated

import typer
from rich.console import Group
from rich.table import Table

from tendernet.agent.cli.app import As, FleetFile, FleetName, app, fleet_config, out


def _every(value: float) -> float:
    if not 0.2 <= value <= 60:
        raise typer.BadParameter(f"{value:g} is not a refresh period between 0.2 and 60 seconds")
    return value


def render(snap, fleet: str, last: int = 12) -> Group:
    """The snapshot as three tables: robots, orders (the latest ``last``), message rates."""
    from tendernet.agent.runtime.watch import RATE_WINDOW_S

    when = f"t = {snap.clock:.1f} sim s" if snap.clock is not None else "no twin"
    robots = Table(title=f"fleet {fleet}: {sum(r.live for r in snap.robots)} of {len(snap.robots)} robots live, "
                         f"{when}", title_justify="left")
    for col in ("robot", "state", "current job", "queue", "done", "battery", "credit"):
        robots.add_column(col, justify="right" if col in ("queue", "done", "battery") else "left")
    for r in snap.robots:
        battery = f"{r.battery * 100:.0f} %" if r.battery is not None else "-"
        robots.add_row(r.robot, r.state if r.live else "[red]down[/]", r.current, str(r.queue), str(r.done),
                       battery, r.credit)
    stages = ", ".join(f"{snap.stages.get(s, 0)} {s}" for s in ("accepted", "allocated", "picking", "delivered"))
    lead = (f"; lead time p50 {snap.lead_p50_s:.1f} / max {snap.lead_max_s:.1f} {snap.clock_name}"
            if snap.lead_p50_s is not None else "")
    if snap.customers:  # a feeder batched customer orders: show those, the fleet's batches in the title
        c_stages = ", ".join(f"{snap.customer_stages.get(s, 0)} {s}"
                             for s in ("accepted", "allocated", "picking", "delivered"))
        c_lead = (f"; lead time p50 {snap.customer_lead_p50_s:.1f} / max {snap.customer_lead_max_s:.1f} "
                  f"{snap.clock_name}" if snap.customer_lead_p50_s is not None else "")
        title = f"customer orders: {c_stages}{c_lead} (fleet orders: {stages})"
        shown, first = snap.customers, "customer order"
    else:
        title, shown, first = f"orders: {stages}{lead}", snap.orders, "order"
    orders = Table(title=title, title_justify="left")
    for col in (first, "tenderer", "stage", "jobs", "done", "unassignable", f"lead ({snap.clock_name})"):
        orders.add_column(col)
    for o in shown[-last:]:
        orders.add_row(o.order_id, o.tenderer, o.stage, str(o.jobs), str(o.done), str(o.unassignable) or "0",
                       f"{o.lead_s:.1f}" if o.lead_s is not None else "-")
    rates = Table(title=f"messages/s by channel (last {RATE_WINDOW_S:g} s)", title_justify="left")
    for channel in snap.rates:
        rates.add_column(channel, justify="right")
    rates.add_row(*(f"{v:.1f}" for v in snap.rates.values()))
    return Group(robots, orders, rates)


@app.command()
def top(
    fleet: FleetName = None,
    config: FleetFile = None,
    as_: As = None,
    every: Annotated[float, typer.Option(help="Refresh period, seconds.", callback=_every)] = 1.0,
    once: Annotated[bool, typer.Option("--once", help="Print one view after a short look, then exit.")] = False,
    max_s: Annotated[float | None, typer.Option("--max-s", help="Stop after this many seconds.")] = None,
) -> None:
    """A live view of a fleet: robots (state, current job, queue, battery, credit), orders, message rates."""
    from rich.live import Live

    from tendernet.agent.runtime.feeder import FleetClient
    from tendernet.agent.runtime.watch import FleetWatch
    from tendernet.protocol import keys
    from tendernet.protocol.messages import Clock, DriveState, Order, WireError, decode

    cfg = fleet_config(fleet, config)
    watch = FleetWatch([r.id for r in cfg.robots])

    def on_any(key: str, payload: bytes) -> None:  # a Zenoh thread: count, store, never block
        watch.count(key, time.monotonic())
        if keys.channel_of(key) == "order":  # a fleet order submitted: which customer orders it holds
            try:
                msg = decode(payload)
            except WireError:
                return
            if isinstance(msg, Order):
                watch.order(msg)

    def on_twin(key: str, payload: bytes) -> None:
        try:
            msg = decode(payload)
        except WireError:
            return
        if msg.sender != keys.TWIN:
            return
        if isinstance(msg, DriveState):
            watch.body(msg)
        elif isinstance(msg, Clock):
            watch.clock(msg.t)

    with FleetClient(cfg, identity=as_, sender="top") as client:
        client.bus.subscribe(keys.everything(cfg.name), on_any)
        client.bus.subscribe(keys.twin_state_all(cfg.name), on_twin)
        client.bus.subscribe(keys.twin_clock(cfg.name), on_twin)

        def view():
            client.pump(0.05)
            now = time.monotonic()
            snap = watch.snapshot(now, client.live(), client.caps, client.contracts(), client.states,
                                  client.twin_live())
            return render(snap, cfg.name)

        t0 = time.monotonic()
        if once:
            client.pump(min(every, 1.5))  # tenderers repeat their state every second
            out.print(view())
            return
        with Live(view(), console=out, refresh_per_second=4, screen=False) as live:
            try:
                while max_s is None or time.monotonic() - t0 < max_s:
                    time.sleep(every)
                    live.update(view())
            except KeyboardInterrupt:
                pass
