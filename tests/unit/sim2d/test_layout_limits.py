"""Layout files have documented limits (docs/instance-format.md, "Limits"); each bad one is one line, exit 2.

The visibility-graph roadmap grows with the square of the obstacle corners (and its
segment test with their cube), so a layout with 2000 obstacles asked numpy for 954 GiB:
the obstacle count is bounded where the file is read, and the roadmap's temporaries are
bounded in size however many points it prices.
"""

from __future__ import annotations

import json
import math
import time
import tracemalloc
from pathlib import Path

import numpy as np
import pytest

from tendernet.sim2d.layout import MAX_OBSTACLES, LayoutError, decode_layout
from tendernet.sim2d.roadmap import EXACT_MAX_CORNERS, Roadmap
from tests.cli import one_line_error as _one_line_error


def _grid(n: int) -> dict:
    """``n`` unit shelves on a 3 m grid: every corner is a roadmap node."""
    side = math.ceil(math.sqrt(n))
    obstacles = [{"id": f"o{k}", "min": [3 * (k % side) + 2, 3 * (k // side) + 2],
                  "max": [3 * (k % side) + 3, 3 * (k // side) + 3]} for k in range(n)]
    return {"name": "grid", "size": [3 * side + 4, 3 * side + 4], "robot_radius": 0.3, "obstacles": obstacles}


def _layout_error(capsys, tmp_path: Path, doc: dict) -> str:
    """The layout through the real CLI: an instance that names it, planned."""
    layout = tmp_path / "layout.json"
    layout.write_text(json.dumps(doc))
    inst = tmp_path / "inst.json"
    inst.write_text(json.dumps({"name": "t", "layout": str(layout),
                                "robots": [{"id": "R", "start": [0.5, 0.5]}], "tasks": [{"id": "a", "at": [1, 1]}]}))
    line = _one_line_error(capsys, "plan", str(inst))
    assert str(layout) in line
    return line


def test_10000_obstacles_are_one_line(capsys, tmp_path):
    assert "at `$.obstacles`" in _layout_error(capsys, tmp_path, _grid(10_000))


def test_one_obstacle_over_the_limit_is_one_line(capsys, tmp_path):
    assert "at `$.obstacles`" in _layout_error(capsys, tmp_path, _grid(MAX_OBSTACLES + 1))


def test_a_floor_over_the_size_limit_is_one_line(capsys, tmp_path):
    assert "at `$.size[0]`" in _layout_error(capsys, tmp_path, {"name": "big", "size": [1e308, 10]})


def test_an_origin_of_1e308_is_one_line(capsys, tmp_path):
    doc = {"name": "far", "size": [10, 10], "origin": [1e308, 0]}
    assert "at `$.origin[0]`" in _layout_error(capsys, tmp_path, doc)


def test_a_rectangle_corner_of_1e308_is_one_line(capsys, tmp_path):
    doc = {"name": "far", "size": [10, 10], "obstacles": [{"id": "s", "min": [1, 1], "max": [1e308, 2]}]}
    assert "at `$.obstacles[0].max[0]`" in _layout_error(capsys, tmp_path, doc)


def test_too_many_zones_are_one_line(capsys, tmp_path):
    zones = [{"id": f"z{k}", "kind": "other", "min": [0, 0], "max": [1, 1]} for k in range(300)]
    assert "at `$.zones`" in _layout_error(capsys, tmp_path, {"name": "z", "size": [10, 10], "zones": zones})


def test_a_long_category_is_one_line(capsys, tmp_path):
    shelf = {"id": "s", "min": [1, 1], "max": [2, 2], "category": "x" * 10**4}
    doc = {"name": "c", "size": [10, 10], "obstacles": [shelf]}
    assert "at `$.obstacles[0].category`" in _layout_error(capsys, tmp_path, doc)


def test_a_robot_radius_over_the_limit_names_its_path():
    try:
        decode_layout(json.dumps({"name": "r", "size": [10, 10], "robot_radius": 11}).encode())
    except LayoutError as exc:
        assert "at `$.robot_radius`" in str(exc)
    else:
        raise AssertionError("accepted")


def test_a_layout_at_the_exact_roadmap_s_limit_builds_in_bounded_memory():
    """The largest layout that gets the exact all-pairs roadmap, and 500 points priced on it."""
    layout = decode_layout(json.dumps(_grid(EXACT_MAX_CORNERS // 4)).encode())
    tracemalloc.start()
    try:
        rm = Roadmap(layout)
        rng = np.random.default_rng(0)
        points = np.array([rm.free_point((float(x), float(y))) for x, y in rng.random((500, 2)) * layout.size])
        dist = rm.distances(points)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert rm.exact and np.isfinite(dist).all()
    assert peak < 256 * 2**20, f"{peak / 2**20:.0f} MiB"


@pytest.mark.slow
def test_a_site_of_2000_shelf_units_builds_its_roadmap_in_seconds_and_bounded_memory():
    """Issue 11: 2000 shelf units (the all-pairs table asked for 954 GiB); the build and 50 points priced."""
    assert MAX_OBSTACLES >= 2000
    layout = decode_layout(json.dumps(_grid(2000)).encode())
    tracemalloc.start()
    try:
        t0 = time.process_time()
        rm = Roadmap(layout)
        build = time.process_time() - t0
        rng = np.random.default_rng(0)
        points = np.array([rm.free_point((float(x), float(y))) for x, y in rng.random((50, 2)) * layout.size])
        dist = rm.distances(points)
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert not rm.exact and np.isfinite(dist).all()
    assert peak < 256 * 2**20, f"{peak / 2**20:.0f} MiB"
    print(f"2000 shelves: built in {build:.1f} s CPU, peak {peak / 2**20:.0f} MiB traced")  # a figure, not a bound
    path = rm.path(tuple(points[0]), tuple(points[1]))
    assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(dist[0, 1], rel=1e-5)
