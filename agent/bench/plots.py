"""bench-fleet's figures as PNGs (matplotlib imported here only: agents never load it)."""

from __future__ import annotations

from pathlib import Path

from tendernet.agent.bench.fleet import FleetBench, SweepPoint


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def histograms_png(res: FleetBench, path: Path) -> Path:
    """Award latency and per-job time-to-settle histograms of one run."""
    plt = _pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.8))
    a.hist(res.latencies_ms, bins=40, color="tab:blue")
    for q, style in ((50, "--"), (99, ":")):
        if res.latencies_ms:
            import numpy as np

            v = float(np.percentile(res.latencies_ms, q))
            a.axvline(v, color="k", linestyle=style, label=f"p{q} {v:.1f} ms")
    a.set_xlabel("award latency (round opened -> confirmed), ms")
    a.set_ylabel("awards")
    a.legend()
    b.hist(res.settle_times_s, bins=40, color="tab:green")
    b.axvline(res.settle_s, color="k", linestyle="--", label=f"settled {res.settle_s:.1f} s (client)")
    b.set_xlabel("time to settle per job (first round -> last confirmation), s")
    b.set_ylabel("jobs")
    b.legend()
    fig.suptitle(f"bench-fleet: {res.robots} agents x {res.tasks} tasks ({res.objective})")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def sweep_png(points: list[SweepPoint], path: Path) -> Path:
    """Time to allocate / settle and resident memory per agent against tasks, one line per agent count."""
    plt = _pyplot()
    done = [(p.robots, p.tasks, p.result) for p in points if p.result is not None]
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    for n in sorted({robots for robots, _, _ in done}):
        pts = sorted(((tasks, res) for robots, tasks, res in done if robots == n), key=lambda p: p[0])
        xs = [tasks for tasks, _ in pts]
        line, = a.plot(xs, [res.settle_s for _, res in pts], marker="o", label=f"{n} agents: settle")
        a.plot(xs, [res.allocate_s for _, res in pts], marker=".", linestyle="--", color=line.get_color(),
               label=f"{n} agents: allocate")
        b.plot(xs, [res.rss_mib_mean for _, res in pts], marker="o", color=line.get_color(), label=f"{n} agents")
    a.set_xlabel("tasks")
    a.set_ylabel("seconds")
    a.set_xscale("log")
    a.set_yscale("log")
    a.legend(fontsize=7)
    a.set_title("time to allocate and settle")
    b.set_xlabel("tasks")
    b.set_ylabel("MiB (mean peak RSS per agent)")
    b.set_xscale("log")
    b.legend(fontsize=7)
    b.set_title("resident memory per agent")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
