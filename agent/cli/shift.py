"""``tendernet run ORDERS.jsonl --config FLEET``: the warehouse shift, and its pictures.

Called by the ``run`` command (agent/cli/twin.py) when its argument is an order file.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from tendernet.agent.cli.app import fail, out


def is_order_file(arg: str) -> bool:
    return arg.endswith(".jsonl")


def shift_lines(res) -> list[str]:
    rep = res.report
    lines = []
    for rid, u in rep.utilisation.items():
        sh = u.shares()
        lines.append(f"{rid:10s} drove {res.driven_m.get(rid, 0.0):8.1f} m; driving {sh['driving_s']:5.1%}, "
                     f"arm {sh['arm_s']:5.1%}, charging {sh['charging_s']:5.1%}, idle {sh['idle_s']:5.1%}")
    if res.energy_used is not None:
        for rid in rep.utilisation:
            lines.append(f"{rid:10s} battery: used {res.energy_used.get(rid, 0.0):6.1%} of a full charge, "
                         f"lowest {res.soc_min.get(rid, 0.0):6.1%}, charged {res.charges.get(rid, 0)} times")
    ratio = rep.completion_s / res.lower_bound_s if res.lower_bound_s > 0 else float("nan")
    lines.append(f"{rep.delivered} of {rep.orders} orders delivered ({res.jobs} jobs, {res.split} orders split), "
                 f"{rep.pieces_picked} of {rep.pieces_ordered} pieces picked, {rep.pieces_placed} placed")
    lines.append(f"completion {rep.completion_s:.0f} simulated s = {ratio:.2f} x the lower bound "
                 f"({res.lower_bound_s:.0f} s); lead time p50 {rep.lead_p50_s:.0f} s, p95 {rep.lead_p95_s:.0f} s, "
                 f"max {rep.lead_max_s:.0f} s; {rep.orders_per_hour:.1f} orders per hour; "
                 f"{rep.contacts} robot contacts; {res.wall_s:.0f} s wall")
    return lines


def run_orders(orders_file: Path, config: Path | None, layout: str | None, speedup: float | None,
               keep: Path | None, as_json: bool) -> None:
    from tendernet.agent.runtime.procs import NegotiationError
    from tendernet.agent.warehouse.catalogue import load_catalogue
    from tendernet.agent.warehouse.shiftrun import run_shift
    from tendernet.agent.warehouse.storage import DEFAULT_LAYOUT
    from tendernet.protocol.fleet import load_fleet
    from tendernet.protocol.orders import read_orders

    if config is None:
        fail("an order file needs a fleet to work it: --config FLEET.toml (e.g. deploy/fleets/paper-warehouse.toml)",
             code=2)
    cfg = load_fleet(config)
    cat = load_catalogue()
    orders = read_orders(orders_file, {s.id for s in cat.skus})
    if not orders:
        fail(f"{orders_file}: no orders in the file", code=2)
    chosen = layout or (cfg.twin.layout if cfg.twin.layout != "open" else DEFAULT_LAYOUT)
    say = (lambda m: None) if as_json else (lambda m: out.print(m, highlight=False, markup=False))
    try:
        res = run_shift(orders, cfg, chosen, speedup or cfg.twin.speedup, workdir=keep, say=say)
    except NegotiationError as exc:
        fail(f"run: {exc}")
    data = res.as_dict()
    if keep is not None:
        from tendernet.sim2d.replay import frames, gantt, load_record, soc_plot

        doc = load_record(keep / "record.json")
        b = cfg.battery
        soc = soc_plot(doc, keep, b.reserve if b else None, b.low if b else None)  # None without a battery
        pics = [*frames(doc, keep, 1), gantt(doc, keep), *([soc] if soc is not None else [])]
        (keep / "report.json").write_text(json.dumps(data, indent=1))
        data["pictures"] = [str(p) for p in pics]
    if as_json:
        sys.stdout.write(json.dumps(data, indent=1) + "\n")
        return
    for line in shift_lines(res):
        out.print(line, highlight=False, markup=False)
    if keep is not None:
        out.print(f"kept in {keep}/: report.json, events.jsonl, record.json, logs, "
                  f"{', '.join(Path(p).name for p in data['pictures'])}", highlight=False, markup=False)
