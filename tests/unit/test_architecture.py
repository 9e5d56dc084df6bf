"""The layering, as rules that fail when someone breaks them (an AST scan, lazy imports included).

The rooms and who may enter them (docs/architecture.md):

* ``agent.planning`` is pure: it imports nothing of the project outside itself;
* ``protocol`` imports nothing of ``agent`` or ``sim2d``; only ``protocol.bus`` imports
  zenoh, and no other protocol module imports the bus;
* ``sim2d`` imports ``protocol`` only (and itself);
* ``agent.drivers`` import ``protocol``, ``agent.drivers.base`` and each other only;
* ``agent.roles`` import ``agent.planning``, ``protocol``, ``agent.drivers.base`` and ``agent.roles``;
* in ``agent``, the twin's geometry (``sim2d.layout``, ``sim2d.roadmap``) is used only by
  the travel-cost seam (``agent.costs``), the instance catalogue and the CLI; the pymunk
  world, the twin server and the replay only by the CLI, which starts them;
* the command line (``agent.cli``) is imported by nothing but itself and the entry point
  (``agent.__main__``): the commands sit on top of everything, nothing sits on them;
* the runtime (``agent.runtime``) and what it stands on (``agent.roles``, ``agent.planning``,
  ``agent.drivers``, ``protocol``, ``sim2d``) import no application room: the chaos campaign
  (``agent.chaos``), the benchmarks (``agent.bench``), the paper's experiments and their figures
  (``agent.experiments``, ``agent.plots``, ``agent.warehouse.experiment``,
  ``agent.warehouse.figures``), the one-shot shift (``agent.warehouse.shiftrun``, ``tendernet
  run``), the certificate authority (``agent.certs``); the applications use the runtime, never
  the reverse;
* no import cycle between the project's modules, lazy imports (inside a function) and
  ``TYPE_CHECKING`` ones included: a lazy import that closes a cycle only hides it;
* no module over 800 lines, no class over 500.

Each rule is a checker over edges or sources, and each is shown to fail on a planted
violation (synthetic sources fed to the same checker, nothing written into the package).
"""

from __future__ import annotations

import ast
import itertools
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


@dataclass(frozen=True)
class Source:
    module: str  # e.g. tendernet.agent.runtime.feeder
    text: str
    is_package: bool = False  # an __init__.py
    path: str = ""  # for messages: agent/runtime/feeder.py


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT)
    parts = [FOLDERS[rel.parts[0]], *rel.parts[1:]]
    parts[-1] = parts[-1][:-3]
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _from_base(node: ast.ImportFrom, module: str, is_package: bool) -> str:
    """The module a ``from X import ...`` names, relative imports resolved."""
    base = node.module or ""
    if node.level:
        pkg = module.split(".") if is_package else module.split(".")[:-1]
        pkg = pkg[: len(pkg) - (node.level - 1)]
        base = ".".join([*pkg, base] if base else pkg)
    return base


def imports_of(source: str, module: str, is_package: bool = False) -> list[tuple[str, int]]:
    """Every module ``source`` imports (anywhere, lazily too), relative imports resolved."""
    out: list[tuple[str, int]] = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            out += [(a.name, node.lineno) for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = _from_base(node, module, is_package)
            out.append((base, node.lineno))
            # `from tendernet.sim2d import world` imports the module tendernet.sim2d.world
            out += [(f"{base}.{a.name}", node.lineno) for a in node.names if a.name != "*"]
    return out


def project_sources() -> list[Source]:
    out = []
    for folder in FOLDERS:
        for path in sorted((ROOT / folder).rglob("*.py")):
            out.append(Source(_module_name(path), path.read_text(), path.name == "__init__.py",
                              str(path.relative_to(ROOT))))
    return out


def edges_of(sources: list[Source]) -> list[Edge]:
    return [Edge(s.module, target, line) for s in sources for target, line in imports_of(s.text, s.module,
                                                                                          s.is_package)]


SOURCES = project_sources()
EDGES = edges_of(SOURCES)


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


# --- the command line, the runtime and the application rooms ------------------------------

CLI = "tendernet.agent.cli"
CLI_ENTRY = "tendernet.agent.__main__"  # `python -m tendernet.agent` (children are spawned so)


def cli_importers(edges: list[Edge]) -> list[str]:
    """Imports of the command line from outside it (the entry point aside)."""
    return [str(e) for e in edges if _in(e.target, CLI) and not _in(e.module, CLI) and e.module != CLI_ENTRY]


RUNTIME = ("tendernet.agent.runtime", "tendernet.agent.roles", "tendernet.agent.planning",
           "tendernet.agent.drivers", "tendernet.protocol", "tendernet.sim2d")
APPLICATIONS = ("tendernet.agent.chaos", "tendernet.agent.bench", "tendernet.agent.experiments",
                "tendernet.agent.plots", "tendernet.agent.warehouse.experiment", "tendernet.agent.warehouse.figures",
                "tendernet.agent.warehouse.shiftrun", "tendernet.agent.certs")


def application_imports(edges: list[Edge]) -> list[str]:
    """Imports of an application room by the runtime or what it stands on."""
    return [str(e) for e in edges if _in(e.module, *RUNTIME) and _in(e.target, *APPLICATIONS)]


def test_nothing_imports_the_cli_but_the_cli_and_the_entry_point():
    assert cli_importers(EDGES) == []


def test_the_runtime_imports_no_application_room():
    assert application_imports(EDGES) == []


def test_the_application_rooms_exist():
    """A rule over renamed-away modules passes vacuously: each room it names is a module or a package."""
    modules = {s.module for s in SOURCES}
    assert [room for room in (*APPLICATIONS, *RUNTIME, CLI, CLI_ENTRY) if room not in modules] == []


# --- import cycles --------------------------------------------------------------------------


def import_graph(sources: list[Source]) -> dict[str, dict[str, int]]:
    """Module -> {project module it imports: first line}, over the given sources only.

    ``from P import m`` is an edge to ``P.m`` when that is a module, else to ``P`` (a name
    in ``P/__init__.py``).  Parent packages are not edges of their own: every import of
    ``P.m`` runs ``P/__init__.py`` first, and a package's ``__init__`` importing its own
    submodules is how Python packages work, not a cycle (an ``__init__`` importing a module
    that imports a *name* from that ``__init__`` is one, and is an edge here).
    Lazy imports and ``TYPE_CHECKING`` ones count: the stricter rule, and the code passes it.
    """
    modules = {s.module for s in sources}
    graph: dict[str, dict[str, int]] = {s.module: {} for s in sources}
    for s in sources:
        found: list[tuple[str, int]] = []
        for node in ast.walk(ast.parse(s.text)):
            if isinstance(node, ast.Import):
                found += [(a.name, node.lineno) for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _from_base(node, s.module, s.is_package)
                subs = [f"{base}.{a.name}" for a in node.names if f"{base}.{a.name}" in modules]
                found += [(m, node.lineno) for m in subs]
                if len(subs) < len(node.names):  # a name of the module itself (a function, a class, *)
                    found.append((base, node.lineno))
        for target, line in found:
            while target and target not in modules:  # `import a.b.c` of a module a.b (a.b.c an attribute)
                target = target.rpartition(".")[0]
            if target and target != s.module:
                graph[s.module].setdefault(target, line)
    return graph


def import_cycles(graph: dict[str, dict[str, int]]) -> list[list[str]]:
    """Every strongly connected set of modules (more than one), each as one cycle through it:
    ``[a, b, ..., a]``.  Tarjan's algorithm, iterative (the graph has hundreds of modules)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = len(index)
        stack.append(root)
        on_stack.add(root)
        while work:
            node, targets = work[-1]
            nxt = next((t for t in targets if t in graph), None)
            if nxt is not None:
                if nxt not in index:
                    index[nxt] = low[nxt] = len(index)
                    stack.append(nxt)
                    on_stack.add(nxt)
                    work.append((nxt, iter(sorted(graph[nxt]))))
                elif nxt in on_stack:
                    low[node] = min(low[node], index[nxt])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    m = stack.pop()
                    on_stack.discard(m)
                    component.append(m)
                    if m == node:
                        break
                if len(component) > 1:
                    components.append(sorted(component))
    return [_cycle_through(graph, set(c)) for c in components]


def _cycle_through(graph: dict[str, dict[str, int]], component: set[str]) -> list[str]:
    """One cycle inside a strongly connected component, from its first module back to it (BFS: a short one)."""
    start = min(component)
    parent: dict[str, str] = {}
    frontier = [start]
    while frontier:
        nxt = []
        for m in frontier:
            for t in sorted(graph[m]):
                if t == start:
                    path = [m]
                    while path[-1] != start:
                        path.append(parent[path[-1]])
                    return [start, *reversed(path[:-1]), start] if m != start else [start, start]
                if t in component and t not in parent:
                    parent[t] = m
                    nxt.append(t)
        frontier = nxt
    raise AssertionError(f"no cycle in {sorted(component)}")  # a component of more than one has one


def _describe(graph: dict[str, dict[str, int]], cycle: list[str]) -> str:
    return " -> ".join(f"{a} (line {graph[a][b]})" for a, b in itertools.pairwise(cycle)) + f" -> {cycle[-1]}"


def test_no_import_cycles():
    graph = import_graph(SOURCES)
    assert sum(len(t) for t in graph.values()) > 200  # a graph that lost its edges would have no cycle
    assert [_describe(graph, c) for c in import_cycles(graph)] == []


# --- sizes ----------------------------------------------------------------------------------

MAX_MODULE_LINES = 800
MAX_CLASS_LINES = 500


def oversized(sources: list[Source]) -> list[str]:
    """Every module over MAX_MODULE_LINES lines and every class over MAX_CLASS_LINES (AST extent)."""
    out = []
    for s in sources:
        where = s.path or s.module
        lines = len(s.text.splitlines())
        if lines > MAX_MODULE_LINES:
            out.append(f"{where}: module of {lines} lines (at most {MAX_MODULE_LINES})")
        for node in ast.walk(ast.parse(s.text)):
            if isinstance(node, ast.ClassDef):
                assert node.end_lineno is not None
                size = node.end_lineno - node.lineno + 1
                if size > MAX_CLASS_LINES:
                    out.append(f"{where}:{node.lineno}: class {node.name} of {size} lines (at most {MAX_CLASS_LINES})")
    return out


def test_no_module_over_800_lines_and_no_class_over_500():
    offenders = oversized(SOURCES)
    assert not offenders, "too large (split them):\n" + "\n".join(offenders)


# --- each rule fails on a planted violation -----------------------------------------------


def _planted(module: str, text: str, is_package: bool = False) -> list[Edge]:
    return edges_of([Source(module, text, is_package)])


@pytest.mark.parametrize("text", [
    "import tendernet.agent.cli\n",
    "from tendernet.agent.cli.app import app\n",
    "from ..cli import fleet\n",
    "def later():\n    from tendernet.agent.cli import main\n",
])
def test_a_planted_cli_import_in_the_runtime_fails_the_rule(text):
    assert cli_importers(_planted("tendernet.agent.runtime.planted", text))
    assert cli_importers(_planted("tendernet.agent.warehouse.planted", text))  # every room, not the runtime only
    # the command line itself and the entry point may
    assert cli_importers(_planted("tendernet.agent.cli.planted", text)) == []
    assert cli_importers(_planted(CLI_ENTRY, text)) == []


@pytest.mark.parametrize("importer, text", [
    ("tendernet.agent.runtime.planted", "from tendernet.agent.warehouse.experiment import lower_bound\n"),
    ("tendernet.agent.runtime.planted", "import tendernet.agent.chaos.campaign\n"),
    ("tendernet.agent.runtime.planted", "def f():\n    from tendernet.agent import certs\n"),
    ("tendernet.agent.roles.planted", "from tendernet.agent.bench import run\n"),
    ("tendernet.agent.planning.planted", "from ..experiments import progress_bar\n"),
    ("tendernet.protocol.planted", "from tendernet.agent.warehouse.shiftrun import run_shift\n"),
    ("tendernet.sim2d", "from tendernet.agent import experiments\n"),
])
def test_a_planted_application_import_in_the_runtime_fails_the_rule(importer, text):
    assert application_imports(_planted(importer, text, is_package=importer == "tendernet.sim2d"))


def test_the_applications_may_use_the_runtime():
    edges = _planted("tendernet.agent.chaos.planted", "from tendernet.agent.runtime.procs import Fleet\n")
    edges += _planted("tendernet.agent.runtime.planted", "from tendernet.agent.warehouse.jobs import orders_jobs\n")
    assert application_imports(edges) == []


def _sources(**texts: str) -> list[Source]:
    """Synthetic modules ``a``, ``b``, ... under ``tendernet.agent.runtime`` (``pkg``: its __init__)."""
    out = []
    for name, text in texts.items():
        module = "tendernet.agent.runtime" if name == "pkg" else f"tendernet.agent.runtime.{name}"
        out.append(Source(module, text, name == "pkg"))
    return out


@pytest.mark.parametrize("a, b", [
    ("from tendernet.agent.runtime.b import f\n", "from tendernet.agent.runtime.a import g\n"),
    ("from tendernet.agent.runtime import b\n", "import tendernet.agent.runtime.a\n"),
    ("from . import b\n", "from .a import g\n"),
    # a lazy import that closes the cycle only hides it
    ("from tendernet.agent.runtime.b import f\n", "def later():\n    from tendernet.agent.runtime.a import g\n"),
])
def test_a_planted_two_module_cycle_fails_the_rule(a, b):
    graph = import_graph(_sources(a=a, b=b, c="from tendernet.agent.runtime.a import g\n"))
    cycles = import_cycles(graph)
    assert cycles == [["tendernet.agent.runtime.a", "tendernet.agent.runtime.b", "tendernet.agent.runtime.a"]]
    assert "tendernet.agent.runtime.a (line 1) -> tendernet.agent.runtime.b" in _describe(graph, cycles[0])


def test_a_planted_longer_cycle_fails_the_rule_and_a_chain_does_not():
    ring = _sources(a="from .b import x\n", b="from .c import x\n", c="from .d import x\n",
                    d="def f():\n    import tendernet.agent.runtime.a\n")
    assert [len(c) for c in import_cycles(import_graph(ring))] == [5]
    chain = _sources(a="from .b import x\n", b="from .c import x\n", c="from .d import x\n", d="import os\n")
    assert import_cycles(import_graph(chain)) == []


def test_a_package_importing_its_own_submodules_is_no_cycle_but_a_name_from_its_init_is():
    fine = _sources(pkg="from tendernet.agent.runtime import a, b\n", a="from tendernet.agent.runtime.b import f\n",
                    b="import json\n")
    assert import_cycles(import_graph(fine)) == []
    cycle = _sources(pkg="from tendernet.agent.runtime import a\n", a="from tendernet.agent.runtime import VERSION\n")
    assert import_cycles(import_graph(cycle)) == [["tendernet.agent.runtime", "tendernet.agent.runtime.a",
                                                   "tendernet.agent.runtime"]]


def test_a_planted_oversized_module_and_class_fail_the_rule():
    small = Source("tendernet.agent.runtime.small", "class A:\n    pass\n" + "x = 1\n" * 700)
    assert oversized([small]) == []
    long_module = Source("tendernet.agent.runtime.long", "x = 1\n" * 801, path="agent/runtime/long.py")
    body = "\n".join(f"    a{k} = {k}" for k in range(500))
    big_class = Source("tendernet.agent.runtime.big", f"import os\n\n\nclass Big:\n{body}\n")
    assert oversized([long_module, big_class]) == [
        "agent/runtime/long.py: module of 801 lines (at most 800)",
        "tendernet.agent.runtime.big:4: class Big of 501 lines (at most 500)"]


@pytest.mark.parametrize("line, expect", [
    ("import tendernet.sim2d", "tendernet.sim2d"),
    ("from tendernet.sim2d import world", "tendernet.sim2d.world"),
    ("from ..drivers import base", "tendernet.agent.drivers.base"),
    ("def f():\n    import zenoh", "zenoh"),
])
def test_the_scan_resolves_every_import_form(line, expect):
    found = [t for t, _ in imports_of(line, "tendernet.agent.roles.bidder")]
    assert expect in found
