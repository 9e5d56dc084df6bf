"""The value types every contract shares: the wire, the instance file and the fleet file.

An id is what can travel in a key expression and on the wire: letters, digits, ``_``,
``.``, ``-``, 1 to 128 characters.  Because the instance and fleet formats use the same
type, an id the wire could not carry is refused where the file is loaded, naming its
JSON path, instead of being rejected later by every agent.  Numbers are bounded so
that a hostile message cannot make a receiver compute with 1e300 or NaN.
"""

from __future__ import annotations

from typing import Annotated

import msgspec

ID_PATTERN = r"^[A-Za-z0-9_.\-]+$"
ID_MAX = 128

Id = Annotated[str, msgspec.Meta(min_length=1, max_length=ID_MAX, pattern=ID_PATTERN)]
Finite = Annotated[float, msgspec.Meta(ge=-1e12, le=1e12)]
NonNegative = Annotated[float, msgspec.Meta(ge=0, le=1e12)]
Positive = Annotated[float, msgspec.Meta(gt=0, le=1e12)]
Count = Annotated[int, msgspec.Meta(ge=0, le=2**31)]
Coord = tuple[Finite, Finite]
Endpoint = Annotated[str, msgspec.Meta(pattern=r"^(tcp|udp|tls|quic)/.+:\d+$")]
