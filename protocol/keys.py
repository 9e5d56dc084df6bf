"""Every Zenoh key expression tendernet uses, built in one place.

```
tn/<fleet>/robot/<id>/alive          liveliness token (membership, failure detection)
tn/<fleet>/robot/<id>/caps           capability announcement (put)
tn/<fleet>/robot/<id>/contracts      queryable: the contracts this robot holds (recovery)
tn/<fleet>/robot/<id>/inbox          messages addressed to one robot (call for bids, award, cancel ...)
tn/<fleet>/order/<order>             new orders
tn/<fleet>/tender/<order>/reply      bids, no-bids, confirms, declines to its tenderer
tn/<fleet>/tender/<order>/news       awarded notices and credit updates for every bidder
tn/<fleet>/twin/<id>/cmd             driver -> twin body: goto, pick, place, cancel
tn/<fleet>/twin/<id>/state           twin -> driver: pose, velocity, mode (sampled)
tn/<fleet>/twin/<id>/event           twin -> driver: completions (arrived, done, cancelled)
tn/<fleet>/twin/clock                the twin's simulated clock
tn/<fleet>/twin/alive                the twin's liveliness token
```
Ids are restricted by the protocol to ``[A-Za-z0-9_.-]``, so they never contain the
key separators or wildcards.
"""

from __future__ import annotations

import re

from tendernet.protocol.types import ID_MAX, ID_PATTERN

_ID = re.compile(ID_PATTERN)
ROOT = "tn"


def _check(kind: str, value: str) -> str:
    if not (len(value) <= ID_MAX and _ID.match(value)):
        raise ValueError(f"{kind} {value!r} is not a valid id (letters, digits, '_', '.', '-'; 1-128)")
    return value


def fleet_root(fleet: str) -> str:
    return f"{ROOT}/{_check('fleet', fleet)}"


def alive(fleet: str, robot: str) -> str:
    return f"{fleet_root(fleet)}/robot/{_check('robot', robot)}/alive"


def alive_all(fleet: str) -> str:
    return f"{fleet_root(fleet)}/robot/*/alive"


def caps(fleet: str, robot: str) -> str:
    return f"{fleet_root(fleet)}/robot/{_check('robot', robot)}/caps"


def caps_all(fleet: str) -> str:
    return f"{fleet_root(fleet)}/robot/*/caps"


def contracts(fleet: str, robot: str) -> str:
    return f"{fleet_root(fleet)}/robot/{_check('robot', robot)}/contracts"


def contracts_all(fleet: str) -> str:
    return f"{fleet_root(fleet)}/robot/*/contracts"


def inbox(fleet: str, robot: str) -> str:
    return f"{fleet_root(fleet)}/robot/{_check('robot', robot)}/inbox"


def order(fleet: str, order_id: str) -> str:
    return f"{fleet_root(fleet)}/order/{_check('order', order_id)}"


def order_all(fleet: str) -> str:
    return f"{fleet_root(fleet)}/order/*"


def reply(fleet: str, order_id: str) -> str:
    return f"{fleet_root(fleet)}/tender/{_check('order', order_id)}/reply"


def reply_all(fleet: str) -> str:
    return f"{fleet_root(fleet)}/tender/*/reply"


def news(fleet: str, order_id: str) -> str:
    return f"{fleet_root(fleet)}/tender/{_check('order', order_id)}/news"


def news_all(fleet: str) -> str:
    return f"{fleet_root(fleet)}/tender/*/news"


def robot_of(key: str) -> str | None:
    """The robot id in a ``tn/<fleet>/robot/<id>/...`` key, else None."""
    parts = key.split("/")
    return parts[3] if len(parts) >= 5 and parts[0] == ROOT and parts[2] == "robot" else None


def twin_cmd(fleet: str, robot: str) -> str:
    return f"{fleet_root(fleet)}/twin/{_check('robot', robot)}/cmd"


def twin_cmd_all(fleet: str) -> str:
    return f"{fleet_root(fleet)}/twin/*/cmd"


def twin_state(fleet: str, robot: str) -> str:
    return f"{fleet_root(fleet)}/twin/{_check('robot', robot)}/state"


def twin_event(fleet: str, robot: str) -> str:
    return f"{fleet_root(fleet)}/twin/{_check('robot', robot)}/event"


def twin_alive(fleet: str) -> str:
    """The twin's liveliness token: outside the robots' key space, so no election counts it."""
    return f"{fleet_root(fleet)}/twin/alive"


def twin_clock(fleet: str) -> str:
    return f"{fleet_root(fleet)}/twin/clock"
