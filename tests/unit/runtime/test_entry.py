"""An agent process starts without the Typer app (runtime/entry.py), and leaves it what it does not understand."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from tendernet.agent.runtime.entry import _parse, fast_agent
from tendernet.agent.runtime.procs import fleet_for
from tendernet.protocol.fleet import dump_fleet
from tendernet.protocol.instance import Instance, Robot, Task


def _fleet_file(tmp_path: Path) -> Path:
    inst = Instance(name="e", robots=[Robot(id="a", start=(0.0, 0.0)), Robot(id="b", start=(1.0, 0.0))],
                    tasks=[Task(id="t", at=(1.0, 1.0))])
    return dump_fleet(fleet_for(inst, "entry", [7701, 7702]), tmp_path / "fleet.json")


def test_what_the_lean_parser_leaves_to_the_app():
    assert _parse(["--robot", "a", "--help"]) is None
    assert _parse(["--robot", "a", "--drop", "1.5"]) is None
    assert _parse(["--robot", "a", "--unknown", "x"]) is None
    assert _parse(["--seed", "x", "--robot", "a"]) is None
    assert _parse(["--drop", "0.1"]) is None  # --robot is required
    ns = _parse(["--robot", "a", "--config", "f.json", "--seed", "3", "--max-s", "2.5", "--faults", "dup=0.1"])
    assert ns is not None and (ns.robot, ns.seed, ns.max_s, ns.faults) == ("a", 3, 2.5, "dup=0.1")


def test_an_unknown_robot_or_a_bad_fault_spec_is_left_to_the_app(tmp_path, monkeypatch):
    import tendernet.agent.runtime.entry as entry

    ran = []
    monkeypatch.setattr(entry, "run_agent", lambda *a, **k: ran.append(a))
    path = str(_fleet_file(tmp_path))
    assert not fast_agent(["--robot", "nobody", "--config", path])
    assert not fast_agent(["--robot", "a", "--config", path, "--faults", "nonsense=1"])
    assert not fast_agent(["--robot", "a", "--config", str(tmp_path / "missing.json")])
    assert ran == []
    assert fast_agent(["--robot", "a", "--config", path, "--seed", "4"])
    assert ran and ran[0][0] == "a" and ran[0][4] == 4


def test_the_agent_process_path_imports_neither_typer_nor_pydantic(tmp_path):
    path = _fleet_file(tmp_path)
    code = ("import sys, tendernet.agent.runtime.entry as e\n"
            "e.run_agent = lambda *a, **k: None\n"
            f"assert e.fast_agent(['--robot', 'a', '--config', {str(path)!r}])\n"
            "import tendernet.agent.runtime.agent\n"
            "heavy = sorted(m for m in ('typer', 'pydantic', 'rich', 'matplotlib', 'pymunk', 'click') "
            "if m in sys.modules)\n"
            "print(heavy)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
