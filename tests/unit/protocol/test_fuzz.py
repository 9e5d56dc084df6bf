"""A fast seeded fuzz sample of the wire decoder (issue 9): 2 * 10^4 inputs, no escape.

The slow campaign (tests/integration/test_fuzz_campaign.py) runs the same families on
more than 10^5 inputs.  A failure names the seed and index of the input that escaped.
"""

from __future__ import annotations

from tendernet.protocol.messages import decode, encode
from tests.wirefuzz import inputs, run, samples, wire_types


def test_the_samples_cover_every_wire_type_and_round_trip():
    assert {type(m) for m in samples()} == wire_types()
    for m in samples():
        assert decode(encode(m)) == m


def test_every_family_is_drawn():
    assert {family for family, _ in inputs(1, 600)} == {"random", "bitflip", "truncate", "mutate", "deep",
                                                         "deep-field"}


def test_twenty_thousand_seeded_inputs_decode_or_raise_wire_error_only():
    report = run(seed=9, n=20_000)
    print(report.line())
    assert report.escapes == [], f"seed 9: {report.escapes[:5]}"
    assert report.accepted > 0 and report.rejected > 10_000  # the sample exercises both outcomes
