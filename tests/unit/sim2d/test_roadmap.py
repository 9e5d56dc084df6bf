"""Layouts and shortest paths around shelves (the travel costs bidders price, issue 4)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tendernet.sim2d.layout import LayoutError, decode_layout, load_layout, shipped_layouts
from tendernet.sim2d.roadmap import Roadmap, segments_blocked


def test_shipped_layouts():
    assert {"paper-warehouse", "paper-sec41", "open"} <= set(shipped_layouts())
    wh = load_layout("paper-warehouse")
    assert wh.size == (54.0, 45.0)
    assert sum(o.kind == "shelf" for o in wh.obstacles) == 24  # section 4.3
    assert {z.kind for z in wh.zones} >= {"picking", "parking", "charging"}


def test_segment_blocking_hand_cases():
    box = np.array([[0.0, 0.0, 2.0, 2.0]])
    p = np.array([[-1.0, 1.0], [-1.0, 3.0], [-1.0, 2.0], [1.0, 1.0]])
    q = np.array([[3.0, 1.0], [3.0, 3.0], [3.0, 2.0], [1.5, 1.5]])
    # through, above, grazing the top edge, inside
    assert segments_blocked(p, q, box).tolist() == [True, False, False, True]


def test_path_around_a_shelf_is_exact():
    layout = decode_layout(json.dumps({"name": "one", "size": [10, 10], "robot_radius": 0.0,
                                       "obstacles": [{"id": "s", "min": [4, 0], "max": [6, 8]}]}).encode())
    rm = Roadmap(layout)
    a, b = (2.0, 4.0), (8.0, 4.0)
    expected = 2 * np.hypot(2.0, 4.0) + 2.0  # up to (4, 8), across the top, down to b
    assert rm.distances(np.array([a, b]))[0, 1] == pytest.approx(expected, abs=1e-5)
    path = rm.path(a, b)
    assert np.sqrt((np.diff(path, axis=0) ** 2).sum(axis=1)).sum() == pytest.approx(expected, abs=1e-5)


def test_distances_are_metric_and_never_shorter_than_straight_lines():
    rm = Roadmap(load_layout("paper-warehouse"))
    rng = np.random.default_rng(4)
    pts = []
    while len(pts) < 40:
        p = rng.random(2) * (54, 45)
        if not ((p[0] > rm.boxes[:, 0]) & (p[0] < rm.boxes[:, 2]) & (p[1] > rm.boxes[:, 1])
                & (p[1] < rm.boxes[:, 3])).any():
            pts.append(p)
    pts = np.array(pts)
    d = rm.distances(pts)
    straight = np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=-1))
    assert (d >= straight - 1e-9).all()
    assert np.allclose(d, d.T)
    assert (d[:, None, :] <= d[:, :, None] + d[None, :, :] + 1e-6).all()  # triangle inequality
    for i, j in rng.integers(0, 40, (15, 2)):
        path = rm.path(tuple(pts[i]), tuple(pts[j]))
        assert not segments_blocked(path[:-1], path[1:], rm.boxes).any()  # never through a shelf
        assert np.sqrt((np.diff(path, axis=0) ** 2).sum(axis=1)).sum() == pytest.approx(d[i, j], abs=1e-6)


def test_open_plane_is_straight_lines():
    rm = Roadmap(load_layout("open"))
    pts = np.array([[0.0, 0.5], [19.0, 0.2], [11.0, 9.5]])
    assert np.allclose(rm.distances(pts), np.sqrt(((pts[:, None] - pts[None]) ** 2).sum(axis=-1)))


def test_sec41_points_are_all_reachable():
    from tendernet.agent.catalog import load_instance

    inst = load_instance("paper-sec41")
    rm = Roadmap(load_layout("paper-sec41"))
    pts = np.array([r.start for r in inst.robots] + [t.at for t in inst.tasks])
    assert np.isfinite(rm.distances(pts)).all()


@pytest.mark.parametrize(("doc", "where"), [
    ({"name": "x", "size": [10, 10], "obstacles": [{"id": "a", "min": [5, 5], "max": [4, 6]}]}, "$.obstacles[0]"),
    ({"name": "x", "size": [10, 10], "obstacles": [{"id": "a", "min": [5, 5], "max": [12, 6]}]}, "$.obstacles[0]"),
    ({"name": "x", "size": [10, -1]}, "$.size[1]"),
    ({"name": "x", "size": [10, 10], "obstacles": [{"id": "a", "min": [1, 1], "max": [2, 2]},
                                                   {"id": "a", "min": [3, 3], "max": [4, 4]}]}, "$.obstacles[1].id"),
])
def test_malformed_layouts_name_the_path(doc, where):
    with pytest.raises(LayoutError) as info:
        decode_layout(json.dumps(doc).encode(), "my.json")
    assert f"`{where}" in str(info.value) and "my.json" in str(info.value)


def test_points_inside_obstacles_are_reported():
    rm = Roadmap(load_layout("paper-warehouse"))
    with pytest.raises(LayoutError, match="inside an obstacle"):
        rm.distances(np.array([[5.0, 13.0], [1.0, 1.0]]))


def _shelf_rows(n: int) -> dict:
    """``n`` 6 x 2 m shelf units in rows with 2.4 m aisles, a warehouse's shape."""
    cols = 8
    obs = [{"id": f"S{k}", "min": [3 + 8.4 * (k % cols), 3 + 4.4 * (k // cols)],
            "max": [9 + 8.4 * (k % cols), 5 + 4.4 * (k // cols)]} for k in range(n)]
    return {"name": "rows", "size": [6 + 8.4 * cols, 6 + 4.4 * -(-n // cols)], "robot_radius": 0.45, "obstacles": obs}


def test_the_sparse_roadmap_is_close_to_the_exact_one_and_never_crosses_a_shelf(monkeypatch):
    """Site-scale layouts get the sparse graph: on a layout both can build, compare them."""
    from tendernet.sim2d import roadmap as roadmap_mod

    layout = decode_layout(json.dumps(_shelf_rows(96)).encode())
    sparse = Roadmap(layout)
    assert not sparse.exact
    monkeypatch.setattr(roadmap_mod, "EXACT_MAX_CORNERS", 10**9)
    exact = Roadmap(layout)
    rng = np.random.default_rng(5)
    pts = []
    while len(pts) < 40:
        p = rng.random(2) * layout.size
        if not exact.inside(p[None], 0.05)[0]:
            pts.append(p)
    pts = np.array(pts)
    d_sparse, d_exact = sparse.distances(pts), exact.distances(pts)
    off = ~np.eye(len(pts), dtype=bool)
    ratio = d_sparse[off] / d_exact[off]
    assert ratio.min() >= 1 - 1e-6  # never shorter than the truth
    assert ratio.mean() < 1.01 and ratio.max() < 1.10, (ratio.mean(), ratio.max())
    for i, j in rng.integers(0, len(pts), (10, 2)):
        if i == j:
            continue
        path = sparse.path(tuple(pts[i]), tuple(pts[j]))
        assert not segments_blocked(path[:-1], path[1:], sparse.boxes).any()
        assert np.hypot(*np.diff(path, axis=0).T).sum() == pytest.approx(d_sparse[i, j], rel=1e-5)


def test_shipped_layouts_keep_the_exact_roadmap():
    for name in ("paper-warehouse", "paper-sec41", "open"):
        assert Roadmap(load_layout(name)).exact
