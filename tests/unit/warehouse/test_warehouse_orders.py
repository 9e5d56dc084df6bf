"""The order file (docs/order-format.md) and the seeded generator's statistics (section 4.3)."""

from __future__ import annotations

import numpy as np
import pytest

from tendernet.agent.warehouse.catalogue import load_catalogue
from tendernet.agent.warehouse.generate import generate_orders
from tendernet.protocol.orders import (
    MAX_LINES,
    Order,
    OrderError,
    OrderLine,
    decode_orders,
    encode_orders,
    read_orders,
)

SKUS = {"E2E-X5ME1", "MY4N-GS-DC24"}
GOOD = b'{"id": "o1", "arrival_s": 0, "lines": [{"sku": "E2E-X5ME1", "qty": 2}]}'


def test_a_good_file_decodes_and_round_trips():
    data = GOOD + b"\n\n" + b'{"id": "o2", "arrival_s": 12.5, "lines": [{"sku": "MY4N-GS-DC24"}]}\n'
    orders = decode_orders(data, "o.jsonl", SKUS)
    assert [o.id for o in orders] == ["o1", "o2"]
    assert orders[1].lines == [OrderLine(sku="MY4N-GS-DC24", qty=1)] and orders[1].arrival_s == 12.5
    assert decode_orders(encode_orders(orders), "again", SKUS) == orders


@pytest.mark.parametrize("line, needle", [
    (b'{"id": "o2", "lines": [{"sku": "E2E-X5", "qty": 1}]}', "o.jsonl:2: unknown SKU 'E2E-X5' - at `$.lines[0].sku`"),
    (b'{"id": "o2", "lines": [{"sku": "E2E-X5ME1", "qty": 0}]}',
     "o.jsonl:2: Expected `int` >= 1 - at `$.lines[0].qty`"),
    (b'{"id": "o2", "lines": [{"sku": "E2E-X5ME1", "qty": 1.5}]}', "at `$.lines[0].qty`"),
    (b'{"id": "o2", "lines": []}', "o.jsonl:2: Expected `array` of length >= 1 - at `$.lines`"),
    (b'{"id": "o2", "arrival_s": -1, "lines": [{"sku": "E2E-X5ME1"}]}', "at `$.arrival_s`"),
    (b'{"id": "o2", "arrival_s": 1e300, "lines": [{"sku": "E2E-X5ME1"}]}', "at `$.arrival_s`"),
    (b'{"id": "o 2", "lines": [{"sku": "E2E-X5ME1"}]}', "not an id"),
    (b'{"id": "o1", "lines": [{"sku": "E2E-X5ME1"}]}', "o.jsonl:2: duplicate order id 'o1' (line 1) - at `$.id`"),
    (b'{"id": "o2", "lines": [{"sku": "E2E-X5ME1"}, {"sku": "E2E-X5ME1"}]}', "listed twice"),
    (b'{"id": "o2", "lines": [{"sku": "E2E-X5ME1", "qtty": 1}]}', "unknown field `qtty` - at `$.lines[0]`"),
    (b'{"lines": [{"sku": "E2E-X5ME1"}]}', "missing required field `id`"),
    (b'{"id": "o2", "lines": [{"sku": "E2E-X5ME1", "qty": 20000}]}', "at `$.lines[0].qty`"),
    (b'{"id": "o2", "lines": [{"sku": "E2E-X5ME1", "qty": 6000}, {"sku": "MY4N-GS-DC24", "qty": 6000}]}',
     "12000 pieces"),
    (b'[1, 2]', "o.jsonl:2: Expected `object`"),
    (b'{"id": "o2", ', "o.jsonl:2:"),
    (b"[" * 10_000, "o.jsonl:2:"),
])
def test_a_bad_line_is_one_error_naming_the_line_and_field(line, needle):
    with pytest.raises(OrderError) as exc:
        decode_orders(GOOD + b"\n" + line + b"\n", "o.jsonl", SKUS)
    msg = str(exc.value)
    assert "\n" not in msg and needle in msg, msg


def test_too_many_lines_in_an_order_is_refused():
    lines = ",".join(f'{{"sku": "s{k}"}}' for k in range(MAX_LINES + 1))
    with pytest.raises(OrderError, match=r"o.jsonl:1: .*at `\$.lines`"):
        decode_orders(f'{{"id": "o", "lines": [{lines}]}}'.encode(), "o.jsonl")


def test_any_sku_goes_without_a_catalogue_and_a_missing_file_is_one_line(tmp_path):
    assert decode_orders(b'{"id": "o", "lines": [{"sku": "anything"}]}')[0].lines[0].sku == "anything"
    with pytest.raises(OrderError, match=r"nope\.jsonl: cannot read"):
        read_orders(tmp_path / "nope.jsonl")


# --- the generator ---------------------------------------------------------------------

@pytest.fixture(scope="module")
def catalogue():
    return load_catalogue()


def test_the_category_mix_is_the_papers(catalogue):
    """38 % relays (with relay modules), 27 % sensors, 15 % controllers, 20 % switches and auxiliary."""
    orders = generate_orders(catalogue, 4000, np.random.default_rng(11))
    category = {s.id: s.category for s in catalogue.skus}
    count: dict[str, int] = {}
    for o in orders:
        for ln in o.lines:
            count[category[ln.sku]] = count.get(category[ln.sku], 0) + ln.qty
    total = sum(count.values())  # about 40 000 pieces: a share's standard error is below 0.25 pp
    share = {c: n / total for c, n in count.items()}
    assert share["relays"] + share["relay-modules"] == pytest.approx(0.38, abs=0.01)
    assert share["sensors"] == pytest.approx(0.27, abs=0.01)
    assert share["controllers"] == pytest.approx(0.15, abs=0.01)
    assert share["switches"] + share["auxiliary"] == pytest.approx(0.20, abs=0.01)
    for c in catalogue.categories:
        assert share[c.id] == pytest.approx(c.share, abs=0.01), c.id


def test_an_order_has_5_to_15_pieces_uniformly(catalogue):
    orders = generate_orders(catalogue, 3300, np.random.default_rng(3))
    pieces = np.array([o.pieces for o in orders])
    assert pieces.min() == 5 and pieces.max() == 15
    counts = np.bincount(pieces, minlength=16)[5:]
    assert counts.min() > 0.7 * 300 and counts.max() < 1.3 * 300  # 300 expected of each of 11 values
    assert pieces.mean() == pytest.approx(10.0, abs=0.25)
    for o in orders[:200]:
        assert len({ln.sku for ln in o.lines}) == len(o.lines)  # a model once per order


def test_arrivals_are_all_at_once_or_poisson(catalogue):
    assert all(o.arrival_s == 0.0 for o in generate_orders(catalogue, 50, np.random.default_rng(0)))
    orders = generate_orders(catalogue, 4000, np.random.default_rng(5), rate_per_min=3.0)
    t = np.array([o.arrival_s for o in orders])
    gaps = np.diff(np.concatenate([[0.0], t]))
    assert (gaps >= 0).all()
    assert gaps.mean() == pytest.approx(20.0, rel=0.05)  # 60 s / 3 orders a minute
    assert gaps.std() == pytest.approx(20.0, rel=0.08)  # exponential: the spread equals the mean
    assert np.mean(gaps < 20.0) == pytest.approx(1 - np.exp(-1), abs=0.03)


def test_the_generator_is_seeded_and_its_orders_are_valid(catalogue):
    a = generate_orders(catalogue, 30, np.random.default_rng(9), rate_per_min=1.0)
    b = generate_orders(catalogue, 30, np.random.default_rng(9), rate_per_min=1.0)
    assert a == b and a != generate_orders(catalogue, 30, np.random.default_rng(10), rate_per_min=1.0)
    assert decode_orders(encode_orders(a), "gen", {s.id for s in catalogue.skus}) == a
    assert len({o.id for o in a}) == 30 and all(isinstance(o, Order) for o in a)
