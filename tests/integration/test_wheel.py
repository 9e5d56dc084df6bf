"""The built wheel: `pip show -f tendernet` lists only tendernet/... (no `agent`, `protocol`, `sim2d`)."""

from __future__ import annotations

import shutil
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
pytestmark = pytest.mark.slow


def test_the_wheel_installs_one_top_level_name(tmp_path):
    # built from a copy, so the build writes nothing into the source tree
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=shutil.ignore_patterns(".git", ".venv", "build", "*.egg-info", "__pycache__",
                                                             ".tendernet", "out", ".pytest_cache", ".ruff_cache"))
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(src)],
                         capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr[-2000:]
    (wheel,) = tmp_path.glob("tendernet-*.whl")
    with zipfile.ZipFile(wheel) as zf:
        names = zf.namelist()
        top_level = next(n for n in names if n.endswith("top_level.txt"))
        assert zf.read(top_level).decode().split() == ["tendernet"]
    assert {n.split("/")[0] for n in names if ".dist-info/" not in n} == {"tendernet"}
    assert any(n.startswith("tendernet/agent/examples/") and n.endswith(".json") for n in names)
    assert any(n.startswith("tendernet/sim2d/layouts/") and n.endswith(".json") for n in names)
