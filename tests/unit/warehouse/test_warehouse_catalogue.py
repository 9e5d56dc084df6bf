"""The catalogue (section 4.3's goods) and the classified storage on paper-warehouse."""

from __future__ import annotations

import json
import math
from importlib import resources

import numpy as np
import pytest

from tendernet.agent.warehouse.catalogue import WarehouseError, load_catalogue
from tendernet.agent.warehouse.storage import classified_storage
from tendernet.sim2d.layout import load_layout

SHIPPED = json.loads(resources.files("tendernet.agent.warehouse").joinpath("data/catalogue.json").read_text())


def test_the_shipped_catalogue_is_the_papers_goods():
    cat = load_catalogue()
    assert len(cat.categories) == 6 and len(cat.skus) == 52
    share = {c.id: c.share for c in cat.categories}
    assert share["relays"] + share["relay-modules"] == pytest.approx(0.38)
    assert share["sensors"] == pytest.approx(0.27) and share["controllers"] == pytest.approx(0.15)
    assert share["switches"] + share["auxiliary"] == pytest.approx(0.20)
    for s in cat.skus:
        assert (60, 40, 30) <= tuple(sorted(s.size_mm, reverse=True)) <= (150, 100, 80), s.id
        assert all(lo <= d <= hi for d, lo, hi in zip(sorted(s.size_mm), (30, 40, 60), (80, 100, 150), strict=True))
        assert 0.1 <= s.mass_kg <= 3.5 and 5.0 <= s.pick_s <= 8.0, s.id
    assert min(s.mass_kg for s in cat.skus) == 0.1 and max(s.mass_kg for s in cat.skus) == 3.5
    assert {"E2E-X5ME1", "MY4N-GS-DC24"} <= {s.id for s in cat.skus}
    assert any(s.id.startswith("G3PE") for s in cat.skus)


def _bad(doc_change):
    doc = json.loads(json.dumps(SHIPPED))
    doc_change(doc)
    return json.dumps(doc)


@pytest.mark.parametrize("change, needle", [
    (lambda d: d["skus"][3].update(category="relay"), "unknown category 'relay'"),
    (lambda d: d["skus"][3].update(category="relay"), "$.skus[3].category"),
    (lambda d: d["skus"][5].update(id=d["skus"][4]["id"]), "duplicate SKU"),
    (lambda d: d["categories"][0].update(share=0.5), "shares sum to"),
    (lambda d: d["skus"][0].update(mass_kg=-1), "$.skus[0].mass_kg"),
    (lambda d: d["skus"][2].update(size_mm=[1, 2]), "$.skus[2].size_mm"),
    (lambda d: d["skus"][1].update(weight=3), "unknown field `weight`"),
    (lambda d: d["skus"][1].update(id="G3PE 215B"), "not an id"),
    (lambda d: d["categories"].append({"id": "cables", "share": 0.0}) or d["categories"][0].update(share=0.2)
     or d["categories"][-1].update(share=0.06), "category 'cables' has a share but no SKU"),
    (lambda d: d["categories"].append(dict(d["categories"][0])), "duplicate category"),
])
def test_a_bad_catalogue_is_one_line_naming_the_file_and_path(tmp_path, change, needle):
    path = tmp_path / "cat.json"
    path.write_text(_bad(change))
    with pytest.raises(WarehouseError) as exc:
        load_catalogue(path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.startswith(str(path)) and needle in msg, msg


@pytest.mark.parametrize("text", ["", "{", "[1, 2]", "null", "[" * 100_000])
def test_a_catalogue_that_is_not_one_is_one_line(tmp_path, text):
    path = tmp_path / "cat.json"
    path.write_text(text)
    with pytest.raises(WarehouseError) as exc:
        load_catalogue(path)
    assert "\n" not in str(exc.value) and str(path) in str(exc.value)


def test_a_missing_catalogue_is_one_line(tmp_path):
    with pytest.raises(WarehouseError, match="cannot read"):
        load_catalogue(tmp_path / "nope.json")


# --- classified storage --------------------------------------------------------------

@pytest.fixture(scope="module")
def storage():
    return classified_storage(load_catalogue())


def _adjacent(a, b) -> bool:
    """Neighbours in a row (gap of an aisle between them) or across an aisle (same column)."""
    (ax0, ay0), (ax1, ay1) = a.min, a.max
    (bx0, by0), (bx1, by1) = b.min, b.max
    same_row = ay0 == by0 and min(abs(ax1 - bx0), abs(bx1 - ax0)) < 3.0
    same_col = ax0 == bx0 and min(abs(ay1 - by0), abs(by1 - ay0)) < 5.0
    return same_row or same_col


def test_each_category_sits_in_adjacent_shelf_units():
    shelves = [o for o in load_layout("paper-warehouse").obstacles if o.kind == "shelf"]
    assert len(shelves) == 24
    cats = {c.id for c in load_catalogue().categories}
    assert {o.category for o in shelves} == cats
    for cat in cats:
        units = [o for o in shelves if o.category == cat]
        reached, frontier = {units[0].id}, [units[0]]
        while frontier:  # connected under adjacency
            u = frontier.pop()
            for v in units:
                if v.id not in reached and _adjacent(u, v):
                    reached.add(v.id)
                    frontier.append(v)
        assert reached == {u.id for u in units}, cat


def test_every_sku_has_a_reachable_pick_point_in_front_of_a_unit_of_its_category(storage):
    layout = load_layout("paper-warehouse")
    cat = load_catalogue()
    units = {o.id: o for o in layout.obstacles}
    boxes = layout.boxes()
    assert set(storage.slots) == {s.id for s in cat.skus}
    for s in cat.skus:
        slot = storage.slots[s.id]
        unit = units[slot.shelf]
        assert unit.category == s.category
        x, y = slot.at
        assert unit.min[0] < x < unit.max[0]  # along the unit
        assert y == pytest.approx(unit.min[1] - layout.robot_radius - 0.35)  # facing the picking area
        inside = (x > boxes[:, 0]) & (x < boxes[:, 2]) & (y > boxes[:, 1]) & (y < boxes[:, 3])
        assert not inside.any(), s.id
    assert len({slot.at for slot in storage.slots.values()}) == len(storage.slots)  # one point per SKU
    assert np.isfinite(storage.dist).all() and storage.dist.shape == (52 + 4, 52 + 4)


def test_the_stations_lie_in_the_picking_zone_and_slotting_is_deterministic(storage):
    zone = load_layout("paper-warehouse").zone("picking")
    for x, y in storage.stations:
        assert zone.min[0] <= x <= zone.max[0] and zone.min[1] <= y <= zone.max[1]
    again = classified_storage(load_catalogue())
    assert again.slots == storage.slots and np.array_equal(again.dist, storage.dist)


def test_travel_between_pick_points_goes_around_the_shelves(storage):
    """Across a shelf row the path is longer than the straight line (the roadmap's costs, not euclid's)."""
    a, b = storage.row["G3PE-215B-DC12-24"], storage.row["G2R-2-SND-DC24"]  # S02 and S08, across S02
    straight = math.dist(storage.points[a], storage.points[b])
    assert storage.dist[a, b] > straight + 1.0


def _layout_file(tmp_path, change):
    doc = json.loads(resources.files("tendernet.sim2d.layouts").joinpath("paper-warehouse.json").read_text())
    change(doc)
    path = tmp_path / "lay.json"
    path.write_text(json.dumps(doc))
    return str(path)


def test_a_layout_without_a_category_s_shelves_is_one_line(tmp_path):
    def drop(doc):
        for o in doc["obstacles"]:
            if o.get("category") == "auxiliary":
                o["category"] = "switches"
    with pytest.raises(WarehouseError, match="no shelf of category 'auxiliary'"):
        classified_storage(load_catalogue(), _layout_file(tmp_path, drop))


def test_a_layout_without_a_picking_zone_is_one_line(tmp_path):
    def drop(doc):
        doc["zones"] = [z for z in doc["zones"] if z["kind"] != "picking"]
    with pytest.raises(WarehouseError, match="no 'picking' zone"):
        classified_storage(load_catalogue(), _layout_file(tmp_path, drop))
