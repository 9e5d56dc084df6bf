"""Where a shift's executed time goes, per robot, from the twin's event log of `tendernet run --keep DIR`.

    python tests/benchmarks/shift_budget.py DIR [--png OUT.png] [--speed 1.5] [--speed-loaded 1.0]

Splits each robot's time up to its last command into: waiting for its first command
(feeding and the first auction, on the twin's clock), driving at the ideal speed (empty
legs over ``speed``, loaded legs, from a pick to the place, over ``speed_loaded``), the
extra of legs without a wait (acceleration and braking), the extra of legs with a
``yield`` (waiting in traffic), the arm (pick, place), and the gaps between commands.
Prints a table and draws a stacked bar chart (matplotlib).
"""

from __future__ import annotations

import argparse
from collections import defaultdict
from pathlib import Path

from tendernet.protocol.twinlog import read_events

PARTS = ("before first command", "driving at speed", "accelerating and braking", "waiting in traffic", "arm",
         "between commands")


def budget(events, speed: float, speed_loaded: float) -> dict[str, dict[str, float]]:
    yields = defaultdict(int)
    for e in events:
        if e.kind == "yield":
            yields[(e.robot, e.cmd_id)] += 1
    out: dict[str, dict[str, float]] = defaultdict(lambda: dict.fromkeys(PARTS, 0.0))
    started, loaded, last_end = {}, defaultdict(bool), {}
    for e in events:
        key = (e.robot, e.cmd_id)
        b = out[e.robot]
        if e.kind in ("goto", "pick", "place", "charge"):
            started[key] = e
            if e.robot in last_end:
                b["between commands"] += e.t - last_end[e.robot]
            else:
                b["before first command"] += e.t
        elif e.kind in ("arrived", "done", "charged") and key in started:
            s = started.pop(key)
            span = e.t - s.t
            last_end[e.robot] = e.t
            if s.kind == "goto":
                ideal = s.length_m / (speed_loaded if loaded[e.robot] else speed)
                b["driving at speed"] += ideal
                b["waiting in traffic" if yields[key] else "accelerating and braking"] += span - ideal
            else:
                b["arm"] += span
                if s.kind == "pick":
                    loaded[e.robot] = True
                elif s.kind == "place":
                    loaded[e.robot] = False
    return dict(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dir", type=Path)
    ap.add_argument("--png", type=Path)
    ap.add_argument("--speed", type=float, default=1.5)
    ap.add_argument("--speed-loaded", type=float, default=1.0)
    args = ap.parse_args()
    b = budget(read_events(args.dir / "events.jsonl"), args.speed, args.speed_loaded)
    print("robot  " + "  ".join(f"{p:>24}" for p in PARTS) + "     total")
    for r in sorted(b):
        print(f"{r:6} " + "  ".join(f"{b[r][p]:24.1f}" for p in PARTS) + f"  {sum(b[r].values()):8.1f}")
    if args.png:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(9, 3.2))
        robots = sorted(b)
        left = [0.0] * len(robots)
        for p in PARTS:
            vals = [b[r][p] for r in robots]
            ax.barh(robots, vals, left=left, label=p)
            left = [x + v for x, v in zip(left, vals, strict=True)]
        ax.set_xlabel("simulated seconds")
        ax.invert_yaxis()
        ax.legend(fontsize=7, ncol=3, loc="upper center", bbox_to_anchor=(0.5, -0.22))
        ax.set_title("where each robot's executed time goes", fontsize=9)
        fig.tight_layout()
        fig.savefig(args.png, dpi=110)
        print(f"wrote {args.png}")


if __name__ == "__main__":
    main()
