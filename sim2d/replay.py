"""Pictures of a twin run: frames, an animated GIF, and a Gantt chart of travel and dwell.

Input is the record ``tendernet world --record`` (or ``tendernet run --keep DIR``)
writes: the layout name, every robot's trail (sampled every 0.5 simulated s) and the
ground-truth events.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.animation import FuncAnimation, PillowWriter
from matplotlib.patches import Rectangle

from tendernet.protocol.twinlog import TwinRecord, read_record
from tendernet.sim2d.layout import Layout, load_layout

# get_cmap is typed to return a Colormap; tab10 is a ListedColormap, whose .colors is its tuple of RGB tuples
_COLOURS = plt.get_cmap("tab10").colors  # type: ignore[attr-defined]
_ZONE_COLOURS = {"picking": "#b8e0b8", "parking": "#c8d8f0", "charging": "#f0e0a0", "storage": "#f4f4f4"}


def load_record(path: Path) -> TwinRecord:
    """The record; :class:`~tendernet.protocol.twinlog.TwinLogError` names a bad file."""
    return read_record(path)


def _draw_layout(ax, layout: Layout) -> None:
    ox, oy = layout.origin
    w, h = layout.size
    ax.add_patch(Rectangle((ox, oy), w, h, fill=False, lw=1.2, ec="0.3"))
    for z in layout.zones:
        ax.add_patch(Rectangle(z.min, z.max[0] - z.min[0], z.max[1] - z.min[1],
                               color=_ZONE_COLOURS.get(z.kind, "#eeeeee"), zorder=0))
        ax.annotate(z.kind, z.min, fontsize=6, color="0.35", xytext=(2, 2), textcoords="offset points")
    for o in layout.obstacles:
        ax.add_patch(Rectangle(o.min, o.max[0] - o.min[0], o.max[1] - o.min[1],
                               color="#8a6d4a" if o.kind == "shelf" else "0.4", zorder=1))
    ax.set_xlim(ox - 0.5, ox + w + 0.5)
    ax.set_ylim(oy - 0.5, oy + h + 0.5)
    ax.set_aspect("equal")


def _task_points(doc: TwinRecord) -> np.ndarray:
    pts = [(e.x, e.y) for e in doc.events if e.kind == "arrived"]
    return np.array(pts) if pts else np.zeros((0, 2))


def frames(doc: TwinRecord, out: Path, count: int = 8) -> list[Path]:
    layout = load_layout(doc.layout)
    t_end = max((tr[-1][0] for tr in doc.trails.values() if tr), default=0.0)
    paths = []
    tasks = _task_points(doc)
    for k, t in enumerate(np.linspace(0, t_end, count)):
        fig, ax = plt.subplots(figsize=(8, 6))
        _draw_layout(ax, layout)
        if len(tasks):
            ax.scatter(tasks[:, 0], tasks[:, 1], marker="x", s=25, c="k", zorder=2)
        for i, (rid, trail) in enumerate(sorted(doc.trails.items())):
            xy = np.array([[x, y] for tt, x, y in trail if tt <= t]) if trail else np.zeros((0, 2))
            if len(xy):
                ax.plot(xy[:, 0], xy[:, 1], "-", color=_COLOURS[i % 10], lw=1.2, zorder=3)
                px, py = xy[-1]  # where the robot is at t
                ax.scatter(px, py, s=60, color=_COLOURS[i % 10], edgecolor="k", zorder=4, label=rid)
        ax.set_title(f"{doc.layout}: t = {t:.1f} s (simulated)", fontsize=10)
        if ax.get_legend_handles_labels()[0]:
            ax.legend(fontsize=7, loc="upper right")
        path = out / f"frame-{k:03d}.png"
        fig.tight_layout()
        fig.savefig(path, dpi=90)
        plt.close(fig)
        paths.append(path)
    return paths


def gif(doc: TwinRecord, out: Path, fps: int = 10, max_frames: int = 120) -> Path:
    layout = load_layout(doc.layout)
    trails = {rid: np.array(tr) for rid, tr in sorted(doc.trails.items()) if tr}
    t_end = max((tr[-1, 0] for tr in trails.values()), default=0.0)
    times = np.linspace(0, t_end, max(2, min(max_frames, int(t_end / 0.5) + 1)))
    fig, ax = plt.subplots(figsize=(7, 5.5))
    _draw_layout(ax, layout)
    tasks = _task_points(doc)
    if len(tasks):
        ax.scatter(tasks[:, 0], tasks[:, 1], marker="x", s=20, c="k", zorder=2)
    lines = {rid: ax.plot([], [], "-", color=_COLOURS[i % 10], lw=1.2, zorder=3)[0] for i, rid in enumerate(trails)}
    dots = {rid: ax.plot([], [], "o", color=_COLOURS[i % 10], mec="k", ms=7, zorder=4)[0]
            for i, rid in enumerate(trails)}
    title = ax.set_title("")

    def update(k: int):
        t = times[k]
        for rid, tr in trails.items():
            seen = tr[tr[:, 0] <= t]
            if len(seen):
                lines[rid].set_data(seen[:, 1], seen[:, 2])
                dots[rid].set_data([seen[-1, 1]], [seen[-1, 2]])
        title.set_text(f"{doc.layout}: t = {t:.1f} s (simulated)")
        return [*lines.values(), *dots.values(), title]

    anim = FuncAnimation(fig, update, frames=len(times), blit=False)
    path = out / "run.gif"
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path


def gantt(doc: TwinRecord, out: Path) -> Path:
    """Travel and arm dwell per robot over simulated time, like the paper's Figures 5 and 6."""
    bars: dict[str, list[tuple[float, float, str, str]]] = {}
    started: dict[tuple[str, str], tuple[float, str]] = {}
    for e in doc.events:
        key = (e.robot, e.cmd_id)
        if e.kind in ("goto", "pick", "place", "charge"):
            started[key] = (e.t, e.kind)
        elif e.kind in ("arrived", "done", "charged") and key in started:
            t0, kind = started.pop(key)
            what = {"goto": "travel", "charge": "charge"}.get(kind, "arm")
            bars.setdefault(e.robot, []).append((t0, e.t - t0, what, e.job_id))
    robots = sorted(doc.trails)
    fig, ax = plt.subplots(figsize=(10, 0.6 * len(robots) + 1.5))
    for i, rid in enumerate(robots):
        for t0, dur, what, job in bars.get(rid, []):
            colour = _COLOURS[i % 10] if what == "travel" else ("gold" if what == "charge" else "0.25")
            ax.barh(i, dur, left=t0, height=0.6 if what == "travel" else 0.35, color=colour, edgecolor="white",
                    lw=0.5, hatch="//" if what == "charge" else None)
            if what == "travel" and job and dur > 0.02 * (ax.get_xlim()[1] or 1):
                ax.text(t0 + dur / 2, i, job, ha="center", va="center", fontsize=6, color="white")
    ax.set_yticks(range(len(robots)))
    ax.set_yticklabels(robots)
    ax.invert_yaxis()
    ax.set_xlabel("simulated time (s)")
    ax.set_title("travel (coloured, labelled with the job), arm dwell (dark), charging (gold, hatched)", fontsize=10)
    ax.grid(axis="x", alpha=0.3)
    path = out / "gantt.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def replay(record: Path, out: Path, frame_count: int = 8) -> list[Path]:
    doc = load_record(record)
    out.mkdir(parents=True, exist_ok=True)
    return [*frames(doc, out, frame_count), gif(doc, out), gantt(doc, out)]


def soc_plot(doc: TwinRecord, out: Path, reserve: float | None = None, low: float | None = None) -> Path | None:
    """State of charge over simulated time per robot (a record of a fleet with a battery), or None."""
    if not doc.soc:
        return None
    fig, ax = plt.subplots(figsize=(10, 4))
    for i, rid in enumerate(sorted(doc.soc)):
        pts = np.array(doc.soc[rid], dtype=np.float64).reshape(-1, 2)
        ax.plot(pts[:, 0], 100.0 * pts[:, 1], color=_COLOURS[i % 10], lw=1.2, label=rid)
        for e in doc.events:
            if e.robot == rid and e.kind == "charge":
                ax.axvline(e.t, color=_COLOURS[i % 10], lw=0.5, ls=":", alpha=0.6)
    for level, name in ((reserve, "reserve"), (low, "low")):
        if level is not None:
            ax.axhline(100.0 * level, color="0.4", lw=0.8, ls="--")
            ax.text(ax.get_xlim()[0], 100.0 * level, f" {name}", va="bottom", fontsize=7, color="0.3")
    ax.set_ylim(0, 102)
    ax.set_xlabel("simulated time (s)")
    ax.set_ylabel("state of charge (%)")
    ax.set_title("state of charge over time (dotted: a charge starts)", fontsize=10)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower left")
    path = out / "soc.png"
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
