"""Instances by name or path: the shipped paper scenarios and seeded random instances."""

from __future__ import annotations

from importlib import resources
from pathlib import Path

import numpy as np

from tendernet.protocol.instance import Instance, InstanceError, Robot, Task, check_instance, decode_instance


def shipped_names() -> list[str]:
    """Names of the examples that ship inside the package (``paper-fig10`` ...)."""
    files = resources.files("tendernet.agent.examples")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".json"))


def load_instance(name_or_path: str) -> Instance:
    """Load an instance file, or a shipped example by name; :class:`InstanceError` names the fault.

    The file's name is prefixed to the message so a one-line error says where it is.
    """
    path = Path(name_or_path)
    if name_or_path in shipped_names() and not path.exists():
        data = resources.files("tendernet.agent.examples").joinpath(f"{name_or_path}.json").read_bytes()
        label = f"{name_or_path} (shipped)"
    else:
        try:
            data = path.read_bytes()
        except FileNotFoundError:
            known = ", ".join(shipped_names())
            raise InstanceError(f"{name_or_path}: no such file or shipped example (shipped: {known})") from None
        except OSError as exc:
            raise InstanceError(f"{name_or_path}: cannot read ({exc.strerror})") from None
        label = str(path)
    try:
        inst = decode_instance(data)
        if inst.layout:
            from tendernet.sim2d.layout import LayoutError, load_layout

            try:
                load_layout(inst.layout)
            except LayoutError as exc:
                raise InstanceError(f"layout: {exc} - at `$.layout`") from None
        return inst
    except InstanceError as exc:
        raise InstanceError(f"{label}: {exc}") from None


def random_instance(
    n_robots: int,
    n_tasks: int,
    seed: int,
    metric: str = "euclidean",
    size: tuple[float, float] = (20.0, 10.0),
    kinds: int = 1,
) -> Instance:
    """A seeded random instance on a ``size`` plane (the paper's 20 x 10 scene by default).

    With ``kinds`` > 1 tasks get one of several kinds and robots random subsets of the
    matching capabilities (every kind stays covered), for heterogeneous fleets.
    """
    rng = np.random.default_rng(seed)
    w, h = size
    starts = rng.random((n_robots, 2)) * (w, h)
    points = rng.random((n_tasks, 2)) * (w, h)
    names = ["move", "load", "unload", "pick"][: max(1, kinds)]
    caps = np.ones((n_robots, len(names)), dtype=int)
    if len(names) > 1:
        caps[:, 1:] = rng.random((n_robots, len(names) - 1)) < 0.6
        for k in range(1, len(names)):
            if not caps[:, k].any():
                caps[rng.integers(n_robots), k] = 1
    task_kind = rng.integers(0, len(names), n_tasks)
    robots = [Robot(id=f"Robot{i + 1}", start=(round(float(x), 3), round(float(y), 3)), speed=0.5,
                    capabilities={names[k]: int(caps[i, k]) for k in range(len(names))})
              for i, (x, y) in enumerate(starts)]
    tasks = [Task(id=str(j), at=(round(float(x), 3), round(float(y), 3)), kind=names[task_kind[j]],
                  requires={"move": 1} | ({names[task_kind[j]]: 1} if task_kind[j] else {}))
             for j, (x, y) in enumerate(points)]
    name = f"random-{n_robots}x{n_tasks}-{metric}-s{seed}" + (f"-k{kinds}" if kinds > 1 else "")
    return check_instance(Instance(name=name, robots=robots, tasks=tasks, metric=metric))  # type: ignore[arg-type]
