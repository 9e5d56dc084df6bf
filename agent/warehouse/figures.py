"""The picture of Figure 13: completion time against the number of orders, per method, with the lower bound."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only; no screen on robots or CI

import matplotlib.pyplot as plt
import numpy as np

_STYLE = {"AGA-CNP": ("tab:blue", "-", "o"), "SGA-CNP": ("tab:orange", "--", "s"),
          "traditional auction": ("tab:green", ":", "^")}


def save_completion_curves(path: Path, counts: list[int], curves: dict[str, np.ndarray], bound: np.ndarray,
                           title: str, ylabel: str = "completion time (s)") -> Path:
    """``curves``: method -> (seeds, len(counts)) times; mean line, min-max band; ``bound``: (seeds, counts)."""
    fig, ax = plt.subplots(figsize=(7.5, 4.8))
    x = np.asarray(counts)
    for name, v in curves.items():
        colour, ls, marker = _STYLE.get(name, ("0.3", "-", "x"))
        mean = v.mean(axis=0)
        ax.plot(x, mean, ls, color=colour, marker=marker, lw=2, label=f"{name} (mean, min-max band)")
        ax.fill_between(x, v.min(axis=0), v.max(axis=0), color=colour, alpha=0.15, lw=0)
    ax.plot(x, bound.mean(axis=0), "-", color="k", lw=1.2, marker="_",
            label="lower bound: (arm dwell + internal routes) / robots")
    ax.set_xlabel("number of orders")
    ax.set_ylabel(ylabel)
    ax.set_xticks(x)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper left")
    ax.set_title(title, fontsize=10)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)
    return path
