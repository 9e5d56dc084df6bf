"""The install layout: one import name, ``tendernet``, mapping the user's top-level folders."""

from __future__ import annotations

import importlib
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
FOLDERS = {"tendernet.agent": "agent", "tendernet.protocol": "protocol", "tendernet.sim2d": "sim2d"}


def _pyproject() -> dict:
    return tomllib.loads((ROOT / "pyproject.toml").read_text())


def test_packaged_modules_match_the_folders():
    """Every folder with an ``__init__.py`` is listed in pyproject, and nothing else is."""
    setup = _pyproject()["tool"]["setuptools"]
    assert setup["package-dir"] == FOLDERS
    on_disk = set()
    for name, folder in FOLDERS.items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder)
            on_disk.add(".".join([name, *rel.parts]))
    assert set(setup["packages"]) == on_disk


def test_every_package_imports_under_the_namespace():
    for name in _pyproject()["tool"]["setuptools"]["packages"]:
        importlib.import_module(name)


def test_a_user_folder_named_like_ours_shadows_nothing(tmp_path):
    """A robot integrator's repository with its own protocol.py, agent/ and sim2d.py."""
    (tmp_path / "protocol.py").write_text("raise SystemExit('the user protocol.py was imported')\n")
    (tmp_path / "sim2d.py").write_text("raise SystemExit('the user sim2d.py was imported')\n")
    (tmp_path / "agent").mkdir()
    (tmp_path / "agent" / "__init__.py").write_text("raise SystemExit('the user agent/ was imported')\n")
    res = subprocess.run([sys.executable, "-m", "tendernet.agent", "plan", "paper-fig10", "--json"],
                         capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert res.returncode == 0, res.stderr
    assert '"total_distance"' in res.stdout
