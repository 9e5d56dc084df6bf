"""Customer orders: ``orders generate`` (a seeded order file) and ``orders jobs`` (orders -> an instance)."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

import typer

from tendernet.agent.cli.app import FleetFile, app, fail, out, positive

orders_app = typer.Typer(help="Customer orders (docs/order-format.md): generate a seeded order file, or turn one "
                              "into pick-by-order jobs for a fleet.", no_args_is_help=True, rich_markup_mode=None)
app.add_typer(orders_app, name="orders")

Catalogue = Annotated[str | None, typer.Option(
    "--catalogue", help="Catalogue JSON file (default: the shipped Omron components of section 4.3).")]


def _rate(value: float | None) -> float | None:
    if value is not None and not 0 < value <= 1e6:
        raise typer.BadParameter(f"must be in (0, 1e6] orders per minute, got {value:g}")
    return value


def _count(value: int) -> int:
    from tendernet.protocol.orders import MAX_ORDERS

    if not 1 <= value <= MAX_ORDERS:
        raise typer.BadParameter(f"must be in 1..{MAX_ORDERS}, got {value}")
    return value


def _wave_s(value: float | None) -> float | None:
    if value is not None and not 0 < value <= 1e9:
        raise typer.BadParameter(f"must be > 0 seconds, got {value:g}")
    return value


@orders_app.command("generate")
def generate(
    count: Annotated[int, typer.Option("--count", "-n", help="Number of orders.", callback=_count)],
    out_file: Annotated[Path, typer.Option("--out", help="Order file to write (JSON lines).")],
    seed: Annotated[int, typer.Option(help="Seed of the generator.")] = 0,
    rate: Annotated[float | None, typer.Option(
        "--rate", help="Poisson arrivals at this many orders per minute (default: all at time 0).",
        callback=_rate)] = None,
    catalogue: Catalogue = None,
) -> None:
    """Seeded orders: 5-15 pieces each, the paper's category mix (38 % relays, 27 % sensors, ...)."""
    import numpy as np

    from tendernet.agent.warehouse.catalogue import load_catalogue
    from tendernet.agent.warehouse.generate import generate_orders
    from tendernet.protocol.orders import encode_orders

    cat = load_catalogue(catalogue)
    orders = generate_orders(cat, count, np.random.default_rng(seed), rate)
    out_file.write_bytes(encode_orders(orders))
    pieces = sum(o.pieces for o in orders)
    when = f", arrivals over {orders[-1].arrival_s:.0f} s" if rate else ", all at time 0"
    out.print(f"wrote {len(orders)} orders ({pieces} pieces{when}) to {out_file}", highlight=False, markup=False,
              soft_wrap=True)


def _instance_name(path: Path) -> str:
    name = re.sub(r"[^A-Za-z0-9_.\-]", "-", path.stem)[:128].strip(".")
    return name or "orders"


@orders_app.command("jobs")
def jobs(
    orders_file: Annotated[Path, typer.Argument(help="Order file (JSON lines, docs/order-format.md).")],
    out_file: Annotated[Path, typer.Option("--out", help="Instance file to write (docs/instance-format.md).")],
    config: FleetFile = None,
    layout: Annotated[str | None, typer.Option(
        help="Layout (shipped name or file); default: the fleet file's [twin] layout, else paper-warehouse.")] = None,
    catalogue: Catalogue = None,
    stations: Annotated[int, typer.Option(
        help="Drop-off stations spread over the layout's picking zone.", callback=positive)] = 4,
    wave_s: Annotated[float | None, typer.Option(
        "--wave-s", help="Orders arriving within the same window of this many seconds form one wave "
                         "(default: one wave).", callback=_wave_s)] = None,
) -> None:
    """Pick by order: each order becomes a job (its pick points in the shortest order, then the picking
    area), split by the robots' payload and tote; writes an instance for `tendernet plan`."""
    from tendernet.agent.warehouse.catalogue import load_catalogue
    from tendernet.agent.warehouse.jobs import fleet_limits, orders_instance, orders_jobs
    from tendernet.agent.warehouse.storage import DEFAULT_LAYOUT, classified_storage
    from tendernet.protocol.fleet import load_fleet
    from tendernet.protocol.instance import Robot, encode
    from tendernet.protocol.orders import read_orders

    if config is None:
        fail("a fleet file is needed for the robots: --config FLEET.toml", code=2)
    fleet = load_fleet(config)
    cat = load_catalogue(catalogue)
    orders = read_orders(orders_file, {s.id for s in cat.skus})
    if not orders:
        fail(f"{orders_file}: no orders in the file", code=2)
    chosen = layout or (fleet.twin.layout if fleet.twin.layout != "open" else DEFAULT_LAYOUT)
    storage = classified_storage(cat, chosen, stations)
    robots = [Robot(id=r.id, start=r.start, speed=r.speed, capabilities=dict(r.capabilities),
                    speed_loaded=r.speed_loaded) for r in fleet.robots]
    limits = fleet_limits([r.capabilities for r in robots])
    job_list = orders_jobs(orders, cat, storage, limits, wave_s)
    inst = orders_instance(_instance_name(orders_file), robots, job_list, storage,
                           source=f"tendernet orders jobs {orders_file.name}: {len(orders)} orders, catalogue "
                                  f"{cat.name}, fleet {fleet.name}, layout {chosen}")
    out_file.write_bytes(encode(inst))
    split = len(job_list) - len(orders)
    dwell = sum(j.dwell_s for j in job_list)
    out.print(f"{len(orders)} orders -> {len(job_list)} jobs ({split} from splitting; "
              f"payload {limits.payload_kg:g} kg, "
              f"tote {limits.tote_l:g} l), {sum(j.pieces for j in job_list)} pieces, arm dwell {dwell:.0f} s; "
              f"wrote {out_file} (plan it: tendernet plan {out_file})", highlight=False, markup=False, soft_wrap=True)
