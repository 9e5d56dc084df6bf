"""The layering, as rules that fail when someone breaks them (an AST scan, lazy imports included).

The rooms and who may enter them (README, "Architecture"):

* ``agent.planning`` is pure: it imports nothing of the project outside itself;
* ``protocol`` imports nothing of ``agent`` or ``sim2d``; only ``protocol.bus`` imports
  zenoh, and no other protocol module imports the bus;
* ``sim2d`` imports ``protocol`` only (and itself);
* ``agent.drivers`` import ``protocol``, ``agent.drivers.base`` and each other only;
* ``agent.roles`` import ``agent.planning``, ``protocol``, ``agent.drivers.base`` and ``agent.roles``;
* in ``agent``, the twin's geometry (``sim2d.layout``, ``sim2d.roadmap``) is used only by
  the travel-cost seam (``agent.costs``), the instance catalogue and the CLI; the pymunk
  world, the twin server and the replay only by the CLI, which starts them.
"""

from __future__ import annotations

import ast
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = {"agent": "tendernet.agent", "protocol": "tendernet.protocol", "sim2d": "tendernet.sim2d"}


@dataclass(frozen=True)
class Edge:
    module: str  # importer, e.g. tendernet.agent.planning.ga
    target: str  # imported module, e.g. tendernet.protocol.instance
    line: int

    def __str__(self) -> str:
        return f"{self.module}:{self.line} imports {self.target}"


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT)
    parts = [FOLDERS[rel.parts[0]], *rel.parts[1:]]
    parts[-1] = parts[-1][:-3]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imports_of(source: str, module: str, is_package: bool = False) -> list[tuple[str, int]]:
    """Every module ``source`` imports (anywhere, lazily too), relative imports resolved."""
    out: list[tuple[str, int]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                pkg = module.split(".") if is_package else module.split(".")[:-1]
                pkg = pkg[: len(pkg) - (node.level - 1)]
                base = ".".join([*pkg, base] if base else pkg)
            out.append((base, node.lineno))
            # `from tendernet.sim2d import world` imports the module tendernet.sim2d.world
            out += [(f"{base}.{a.name}", node.lineno) for a in node.names if a.name != "*"]
    return out


def all_edges() -> list[Edge]:
    edges = []
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*.py")):
            module = _module_name(path)
            for target, line in imports_of(path.read_text(), module, path.name == "__init__.py"):
                edges.append(Edge(module, target, line))
    return edges


EDGES = all_edges()


def _in(name: str, *packages: str) -> bool:
    return any(name == p or name.startswith(p + ".") for p in packages)


def _project(name: str) -> bool:
    return _in(name, "tendernet")


def _violations(importers: tuple[str, ...], allowed: tuple[str, ...], exempt: tuple[str, ...] = ()) -> list[str]:
    return [str(e) for e in EDGES if _in(e.module, *importers) and not _in(e.module, *exempt)
            and _project(e.target) and not _in(e.target, *allowed)]


def test_the_scan_sees_every_package():
    importers = {e.module.split(".")[1] for e in EDGES}
    assert importers == {"agent", "protocol", "sim2d"}
    assert len(EDGES) > 200  # a scan that found nothing would pass every rule


def test_planning_is_pure():
    assert _violations(("tendernet.agent.planning",), ("tendernet.agent.planning",)) == []


def test_protocol_imports_nothing_of_agent_or_sim2d():
    assert _violations(("tendernet.protocol",), ("tendernet.protocol",)) == []


def test_only_the_bus_imports_zenoh_and_nobody_in_protocol_imports_the_bus():
    zenoh_users = {e.module for e in EDGES if _in(e.target, "zenoh") and _in(e.module, "tendernet.protocol")}
    assert zenoh_users == {"tendernet.protocol.bus"}
    bus_users = [str(e) for e in EDGES if e.target == "tendernet.protocol.bus" and _in(e.module, "tendernet.protocol")]
    assert bus_users == []


def test_sim2d_imports_protocol_only():
    assert _violations(("tendernet.sim2d",), ("tendernet.sim2d", "tendernet.protocol")) == []


def test_drivers_import_protocol_and_the_driver_base_only():
    """A driver (the twin's, a real robot's) needs nothing of the runtime, nor of another driver."""
    base = ("tendernet.protocol", "tendernet.agent.drivers.base")
    wrong = [str(e) for e in EDGES if _in(e.module, "tendernet.agent.drivers") and _project(e.target)
             and not _in(e.target, *base) and e.target != "tendernet.agent.drivers"]
    assert wrong == []


def test_roles_import_planning_protocol_and_the_driver_base():
    allowed = ("tendernet.agent.roles", "tendernet.agent.planning", "tendernet.protocol",
               "tendernet.agent.drivers.base")
    assert _violations(("tendernet.agent.roles",), allowed) == []


def test_the_agent_uses_the_twin_only_through_the_cost_seam_and_the_cli():
    geometry = ("tendernet.sim2d.layout", "tendernet.sim2d.roadmap")
    wrong = [str(e) for e in EDGES if _in(e.module, "tendernet.agent") and _in(e.target, "tendernet.sim2d")
             and not (_in(e.target, *geometry) and e.module in GEOMETRY_USERS)
             and not _in(e.module, "tendernet.agent.cli")]
    assert wrong == []


GEOMETRY_USERS = {"tendernet.agent.costs", "tendernet.agent.catalog", "tendernet.agent.chargers"}


@pytest.mark.parametrize("line, expect", [
    ("import tendernet.sim2d", "tendernet.sim2d"),
    ("from tendernet.sim2d import world", "tendernet.sim2d.world"),
    ("from ..drivers import base", "tendernet.agent.drivers.base"),
    ("def f():\n    import zenoh", "zenoh"),
])
def test_the_scan_resolves_every_import_form(line, expect):
    found = [t for t, _ in imports_of(line, "tendernet.agent.roles.bidder")]
    assert expect in found
