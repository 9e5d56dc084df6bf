"""The rule of agent/planning/: arrays in, arrays out.

Its modules import nothing of the project outside ``tendernet.agent.planning`` (no
protocol, no sim2d, no runtime), do no file I/O and read no clock except through a stop
criterion passed in (``stop.py``'s default clock for :class:`Deadline`).
"""

import ast
from pathlib import Path

import pytest

import tendernet.agent.planning as planning

PLANNING = Path(planning.__file__).parent
MODULES = sorted(PLANNING.glob("*.py"))
# Standard-library modules that reach files, processes or clocks.
IMPURE = {"os", "io", "pathlib", "shutil", "tempfile", "subprocess", "socket", "pickle", "json", "csv",
          "sqlite3", "datetime", "time", "importlib", "msgspec", "zenoh", "logging"}
CLOCK_ALLOWED = {"stop.py": {"time"}}  # Deadline's default clock: time.monotonic, passed in, never read


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names.append("." * node.level + (node.module or ""))
    return names


def test_planning_has_modules():
    assert {"problem.py", "ga.py", "auction.py", "stop.py"} <= {m.name for m in MODULES}


@pytest.mark.parametrize("module", MODULES, ids=lambda p: p.name)
def test_planning_imports_only_planning_numpy_and_pure_stdlib(module):
    for name in _imports(module):
        assert not name.startswith("."), f"{module.name}: relative import {name}"
        top = name.split(".")[0]
        if top == "tendernet":
            assert name.startswith("tendernet.agent.planning"), f"{module.name} imports {name}"
        assert top not in IMPURE - CLOCK_ALLOWED.get(module.name, set()), f"{module.name} imports {name}"


@pytest.mark.parametrize("module", MODULES, ids=lambda p: p.name)
def test_planning_does_no_file_io(module):
    tree = ast.parse(module.read_text())
    calls = {n.func.id for n in ast.walk(tree) if isinstance(n, ast.Call) and isinstance(n.func, ast.Name)}
    assert not calls & {"open", "print", "input", "exec", "eval", "__import__"}, module.name
    attrs = {n.attr for n in ast.walk(tree) if isinstance(n, ast.Attribute)}
    assert not attrs & {"read_text", "read_bytes", "write_text", "write_bytes", "load", "save", "loadtxt",
                        "savetxt", "fromfile", "tofile", "perf_counter", "time", "sleep"}, module.name
