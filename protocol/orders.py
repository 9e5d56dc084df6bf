"""The order file (docs/order-format.md): customer orders as JSON lines, one order a line.

```json
{"id": "o0001", "arrival_s": 0.0, "lines": [{"sku": "E2E-X5ME1", "qty": 2}, {"sku": "MY4N-GS-DC24", "qty": 1}]}
```
``id`` is an :data:`~tendernet.protocol.types.Id` (the order's jobs are named after it),
``arrival_s`` when the order arrives (simulated seconds from the start of the shift),
``lines`` what it asks for: a SKU and how many pieces of it.  Blank lines are skipped.

Decoding checks each line with msgspec and then what a schema cannot: order ids unique
in the file, a SKU listed once per order, every SKU known to the catalogue (when the
caller passes the catalogue's ids; this module imports nothing of the agent).  Every
failure is one :class:`OrderError` line naming the file, the line number and the JSON
path of the field: ``orders.jsonl:3: unknown SKU 'X1' - at `$.lines[1].sku```.

Limits: at most :data:`MAX_ORDERS` orders a file, :data:`MAX_LINES` lines an order,
1 .. :data:`~tendernet.protocol.types.MAX_PIECES` pieces a line and an order, an
arrival within :data:`MAX_ARRIVAL_S` (a year).

Evolution rules as for the instance file: new fields get defaults; unknown fields are
refused (a typo in ``qty`` must not silently order nothing).
"""

from __future__ import annotations

from collections.abc import Container, Iterable
from typing import Annotated

import msgspec

from tendernet.protocol.errors import TendernetError
from tendernet.protocol.types import MAX_PIECES, Id, explain

MAX_ORDERS = 100_000
MAX_LINES = 256  # distinct SKUs in one order
MAX_ARRIVAL_S = 366 * 86_400.0
MAX_LINE_BYTES = 1 << 20  # one order line of the file


class OrderError(TendernetError, ValueError):
    """A malformed order file; the message names the file, the line number and the field."""


class OrderLine(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    sku: Id
    qty: Annotated[int, msgspec.Meta(ge=1, le=MAX_PIECES)] = 1


class Order(msgspec.Struct, frozen=True, kw_only=True, forbid_unknown_fields=True):
    id: Id
    arrival_s: Annotated[float, msgspec.Meta(ge=0, le=MAX_ARRIVAL_S)] = 0.0  # simulated s from the shift's start
    lines: Annotated[list[OrderLine], msgspec.Meta(min_length=1, max_length=MAX_LINES)]

    @property
    def pieces(self) -> int:
        return sum(line.qty for line in self.lines)


_decoder = msgspec.json.Decoder(Order)


def check_order(order: Order, skus: Container[str] | None = None) -> Order:
    """One order's semantic checks; :class:`OrderError` carries the JSON path (no file, no line)."""
    seen: set[str] = set()
    for k, line in enumerate(order.lines):
        if line.sku in seen:
            raise OrderError(f"SKU {line.sku!r} listed twice in order {order.id!r} - at `$.lines[{k}].sku`")
        seen.add(line.sku)
        if skus is not None and line.sku not in skus:
            raise OrderError(f"unknown SKU {line.sku!r} - at `$.lines[{k}].sku`")
    if order.pieces > MAX_PIECES:
        raise OrderError(f"order {order.id!r} has {order.pieces} pieces, more than {MAX_PIECES} - at `$.lines`")
    return order


def decode_orders(data: bytes, label: str = "orders", skus: Container[str] | None = None) -> list[Order]:
    """Parse an order file (JSON lines); ``skus``: the SKU ids an order may name (None: any)."""
    orders: list[Order] = []
    ids: dict[str, int] = {}
    for number, raw in enumerate(data.split(b"\n"), start=1):
        if not raw.strip():
            continue
        where = f"{label}:{number}"
        if len(raw) > MAX_LINE_BYTES:
            raise OrderError(f"{where}: line longer than {MAX_LINE_BYTES} bytes")
        if len(orders) >= MAX_ORDERS:
            raise OrderError(f"{where}: more than {MAX_ORDERS} orders in one file")
        try:
            order = _decoder.decode(raw)
        except msgspec.DecodeError as exc:  # ValidationError too: it names the field's path
            raise OrderError(f"{where}: {explain(str(exc))}") from None
        except RecursionError:
            raise OrderError(f"{where}: nested too deeply to be an order") from None
        try:
            check_order(order, skus)
        except OrderError as exc:
            raise OrderError(f"{where}: {exc}") from None
        if order.id in ids:
            raise OrderError(f"{where}: duplicate order id {order.id!r} (line {ids[order.id]}) - at `$.id`")
        ids[order.id] = number
        orders.append(order)
    return orders


def encode_orders(orders: Iterable[Order]) -> bytes:
    """The order file: one compact JSON object a line."""
    return b"".join(msgspec.json.encode(o) + b"\n" for o in orders)


def read_orders(path, skus: Container[str] | None = None) -> list[Order]:
    """Read an order file; :class:`OrderError` names the file (and the line) of a fault."""
    from pathlib import Path

    try:
        data = Path(path).read_bytes()
    except OSError as exc:
        raise OrderError(f"{path}: cannot read ({exc.strerror})") from None
    return decode_orders(data, str(path), skus)
