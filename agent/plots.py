"""Pictures: route maps like the paper's Figures 8-11, and cost curves like Figure 7."""

from __future__ import annotations

import itertools
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no screen on robots or CI

import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes

from tendernet.agent.planning.problem import Problem
from tendernet.agent.planning.route import route_cost

# get_cmap is typed to return a Colormap; tab10 and Dark2 are ListedColormaps, whose .colors
# are tuples of RGB tuples
_COLOURS = plt.get_cmap("tab10").colors + plt.get_cmap("Dark2").colors  # type: ignore[attr-defined]


def draw_routes(ax: Axes, problem: Problem, routes: list[list[int]], title: str = "",
                highlight: set[int] | None = None) -> None:
    """Robots (squares), task points with ids, one colour per robot, distances in the legend."""
    xy = problem.coords
    n = problem.n_robots
    ax.scatter(xy[n:, 0], xy[n:, 1], s=18, c="0.55", zorder=2)
    total = 0.0
    for i, route in enumerate(routes):
        colour = _COLOURS[i % len(_COLOURS)]
        path = np.array([i, *route], dtype=np.intp)
        length = route_cost(problem.dist, i, route)
        total += length
        if problem.metric == "manhattan" and len(path) > 1:  # draw the L-shaped legs
            pts = [xy[path[0]]]
            for a, b in itertools.pairwise(path):
                pts += [np.array([xy[b, 0], xy[a, 1]]), xy[b]]
            line = np.array(pts)
        else:
            line = xy[path]
        ax.plot(line[:, 0], line[:, 1], "-", color=colour, lw=1.6, zorder=3,
                label=f"{problem.robot_ids[i]}: {length:.2f}")
        ax.scatter(xy[i, 0], xy[i, 1], marker="s", s=90, color=colour, edgecolor="k", zorder=4)
        ax.annotate(problem.robot_ids[i], xy[i], textcoords="offset points", xytext=(6, -12),
                    fontsize=8, color=colour, weight="bold")
    for j in range(problem.n_tasks):
        node = n + j
        bold = highlight is not None and j in highlight
        ax.annotate(problem.task_ids[j], xy[node], textcoords="offset points", xytext=(3, 3),
                    fontsize=8 if bold else 7, color="crimson" if bold else "k",
                    weight="bold" if bold else "normal")
    ax.set_title(f"{title}\ntotal distance {total:.2f}" if title else f"total distance {total:.2f}",
                 fontsize=10)
    ax.legend(fontsize=7, loc="best", framealpha=0.8)
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.25)


def save_route_map(path: str | Path, problem: Problem, routes: list[list[int]], title: str = "") -> Path:
    fig, ax = plt.subplots(figsize=(8, 5))
    draw_routes(ax, problem, routes, title)
    return _save(fig, path)


def save_route_maps(path: str | Path, panels: list[tuple[Problem, list[list[int]], str]],
                    highlights: list[set[int] | None] | None = None) -> Path:
    """Several route maps side by side (e.g. traditional vs improved)."""
    fig, axes = plt.subplots(1, len(panels), figsize=(7 * len(panels), 4.8), squeeze=False)
    for k, (ax, (problem, routes, title)) in enumerate(zip(axes[0], panels, strict=True)):
        draw_routes(ax, problem, routes, title, highlights[k] if highlights else None)
    return _save(fig, path)


def save_cost_curves(path: str | Path, x: list[int], panels: list[tuple[dict[str, np.ndarray], str]],
                     xlabel: str, ylabel: str, title: str) -> Path:
    """Mean (+-1 std bars) and min-max band over seeds; each curve is (seeds, len(x))."""
    fig, axes = plt.subplots(1, len(panels), figsize=(7.5 * len(panels), 4.5), squeeze=False)
    for ax, (curves, subtitle) in zip(axes[0], panels, strict=True):
        for k, (name, values) in enumerate(curves.items()):
            values = np.asarray(values)
            mean, std = values.mean(axis=0), values.std(axis=0)
            colour = _COLOURS[k]
            ax.errorbar(x, mean, yerr=std, marker="o", ms=4, capsize=3, color=colour, label=name)
            ax.fill_between(x, values.min(axis=0), values.max(axis=0), color=colour, alpha=0.12)
        ax.set_xscale("log")
        ax.set_xticks(x)
        ax.set_xticklabels([str(v) for v in x], fontsize=8)
        ax.minorticks_off()
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(subtitle, fontsize=10)
        ax.grid(alpha=0.3)
        ax.legend()
    fig.suptitle(title, fontsize=11)
    return _save(fig, path)


def _save(fig: plt.Figure, path: str | Path) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
