"""Decode throughput of the wire, with and without the nesting check, in one run (issue 9).

    python tests/benchmarks/bench_decode.py [--seconds 0.5]

For each input (valid CallForBids of 10, 200 and 5000 jobs; garbage: random bytes and
deep nesting) it prints messages/s and MB/s of :func:`tendernet.protocol.messages.decode`
as shipped ("with check") and with :func:`nesting_exceeds` switched off ("without"),
and the ratio with / without (1.0 = the check costs nothing; above 1 = faster with it).
Without the check, deep nesting is still refused, by msgspec's RecursionError (mapped
to WireError), after it recursed ~1000 levels.
"""

from __future__ import annotations

import argparse
import contextlib
import random
import time
from collections.abc import Callable

from tendernet.protocol import messages
from tendernet.protocol.messages import CallForBids, JobSpec, WireError, decode, encode


def call_for_bids(n: int) -> bytes:
    jobs = [JobSpec(job_id=f"t{i}", at=(float(i % 97), 2.5 + i % 13), requires={"payload": 3.0}, service_s=2.0)
            for i in range(n)]
    return encode(CallForBids(sender="r1", msg_id="r1.123456789.1", order_id="wave0", round=1, tenderer="r1",
                              pool=jobs))


def inputs() -> dict[str, bytes]:
    rng = random.Random(9)
    return {
        "cfp 10 jobs": call_for_bids(10),
        "cfp 200 jobs": call_for_bids(200),
        "cfp 5000 jobs": call_for_bids(5000),
        "garbage: random 1 KB": rng.randbytes(1024),
        "garbage: 1000-deep arrays (1 KB)": b"\x91" * 1000 + b"\xc0",
        "garbage: 1000-deep maps (3 KB)": b"\x81\xa1a" * 1000 + b"\xc0",
        "garbage: 10000-deep maps (30 KB)": b"\x81\xa1a" * 10_000 + b"\xc0",
    }


def rate(data: bytes, seconds: float) -> float:
    """Decodes per second of ``data`` (valid or not), measured for about ``seconds``."""
    n, t0 = 0, time.perf_counter()
    while True:
        for _ in range(10):
            with contextlib.suppress(WireError):
                decode(data)
        n += 10
        dt = time.perf_counter() - t0
        if dt >= seconds:
            return n / dt


def measure(seconds: float = 0.5, out: Callable[[str], None] = print) -> dict[str, float]:
    """Print the table; return input -> ratio (throughput with the check / without)."""
    shipped = messages.nesting_exceeds
    ratios = {}
    out(f"{'input':34} {'bytes':>9} {'with check msg/s':>17} {'MB/s':>7} {'without msg/s':>14} {'MB/s':>7} "
        f"{'ratio':>6}")
    for name, data in inputs().items():
        with_check = rate(data, seconds)
        messages.nesting_exceeds = lambda data, limit=messages.MAX_NESTING: False
        try:
            without = rate(data, seconds)
        finally:
            messages.nesting_exceeds = shipped
        ratios[name] = with_check / without
        out(f"{name:34} {len(data):9d} {with_check:17,.0f} {with_check * len(data) / 1e6:7.1f} {without:14,.0f} "
            f"{without * len(data) / 1e6:7.1f} {ratios[name]:6.2f}")
    return ratios


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=0.5, help="measuring time per input and variant")
    measure(parser.parse_args().seconds)
