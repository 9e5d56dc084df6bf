"""The one travel-cost seam (agent/costs.py): metric in the open, roadmap paths around a layout."""

import numpy as np
import pytest

from tendernet.agent import costs
from tendernet.agent.planning.distance import distance_matrix
from tendernet.sim2d.layout import load_layout
from tendernet.sim2d.roadmap import Roadmap

POINTS = np.array([[6.0, 10.5], [20.0, 40.0], [3.0, 3.0], [2.0, 25.0], [10.0, 30.0]])


def test_without_a_layout_it_is_the_metric():
    for metric in ("euclidean", "manhattan"):
        for layout in (None, ""):
            assert (costs.travel_costs(metric, layout)(POINTS) == distance_matrix(POINTS, metric=metric)).all()


def test_layout_costs_equal_the_roadmap_distances():
    for radius in (None, 0.4):
        got = costs.travel_costs("euclidean", "paper-warehouse", radius)(POINTS)
        want = Roadmap(load_layout("paper-warehouse"), radius).distances(POINTS)
        assert got == pytest.approx(want, rel=0, abs=0)
    # shelves lie between some points: paths are longer than the straight line somewhere
    assert (got > distance_matrix(POINTS) + 1e-9).any()


def test_one_roadmap_is_built_per_layout_and_radius(monkeypatch):
    built = []

    class Counting(Roadmap):
        def __init__(self, layout, radius=None):
            built.append((layout.name, radius))
            super().__init__(layout, radius)

    monkeypatch.setattr(costs, "Roadmap", Counting)
    costs.roadmap.cache_clear()
    try:
        for _ in range(3):
            costs.travel_costs("euclidean", "paper-warehouse", 0.3)(POINTS)
            costs.travel_costs("manhattan", "paper-warehouse", 0.3)(POINTS)  # the metric does not matter here
            costs.travel_costs("euclidean", "paper-warehouse", 0.5)(POINTS)
            costs.travel_costs("euclidean", "open")(POINTS)
        assert len(built) == 3
        assert sorted(built, key=str) == sorted([("paper-warehouse", 0.3), ("paper-warehouse", 0.5),
                                                 ("open", None)], key=str)
    finally:
        costs.roadmap.cache_clear()  # later tests must not see the counting class
