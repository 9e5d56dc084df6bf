"""Every Zenoh key expression tendernet uses, built in one place.

Every key names the principal that publishes on it (issue 9): everything a robot, a
feeder or the twin puts, declares as a liveliness token, or answers from a queryable
lives under ``tn/<fleet>/from/<sender>/``.  With TLS the fleet's Zenoh ACL lets the
certificate whose common name is ``<sender>`` speak there and nowhere else, so the key a
message arrives on is an authenticated identity; receivers also refuse a message whose
``sender`` field differs from its key's (:func:`sender_of`), so with or without ACL the
payload can never claim more than the key.

```
tn/<fleet>/from/<id>/alive             robot <id>'s liveliness token (membership, failure detection)
tn/<fleet>/from/<id>/caps              its capability announcement (put)
tn/<fleet>/from/<id>/contracts         queryable: the contracts it holds (recovery); replies come back on it
tn/<fleet>/from/<id>/to/<robot>        a message from <id> to one robot: calls for bids, awards, cancels
                                       from a tenderer; bids, confirmations, results to the tenderer
tn/<fleet>/from/<id>/order/<order>     a new order, submitted by <id> (a feeder or a robot)
tn/<fleet>/from/<id>/news/<order>      awarded notices, order states, credit updates from tenderer <id>
tn/<fleet>/from/<id>/drive             driver -> twin: goto, pick, place, cancel for <id>'s own body
tn/<fleet>/from/twin/body/<id>/state   twin -> driver: pose, velocity, mode (sampled)
tn/<fleet>/from/twin/body/<id>/event   twin -> driver: completions (arrived, done, cancelled)
tn/<fleet>/from/twin/clock             the twin's simulated clock
tn/<fleet>/from/twin/up                the twin's liveliness token (not ``alive``: no election counts it)
```
Ids are restricted by the protocol to ``[A-Za-z0-9_.-]``, so they never contain the
key separators or wildcards.  :data:`TWIN` is the twin's principal; a fleet file
cannot name a robot so.
"""

from __future__ import annotations

import re

from tendernet.protocol.types import ID_MAX, ID_PATTERN

_ID = re.compile(ID_PATTERN)
ROOT = "tn"
FROM = "from"
TWIN = "twin"  # the digital twin's principal (its certificate's common name in a secured fleet)


def _check(kind: str, value: str) -> str:
    if not (len(value) <= ID_MAX and _ID.match(value)):
        raise ValueError(f"{kind} {value!r} is not a valid id (letters, digits, '_', '.', '-'; 1-128)")
    return value


def fleet_root(fleet: str) -> str:
    return f"{ROOT}/{_check('fleet', fleet)}"


def everything(fleet: str) -> str:
    """Every key of the fleet (``tendernet top`` counts what flows; nothing acts on it)."""
    return f"{fleet_root(fleet)}/**"


def channel_of(key: str) -> str:
    """What a fleet key carries, from its shape alone: ``alive``, ``caps``, ``to``, ``news``, ``body``, ..."""
    parts = key.split("/")
    return parts[4] if len(parts) >= 5 and parts[0] == ROOT and parts[2] == FROM else "?"


def twin_state_all(fleet: str) -> str:
    return f"{_from(fleet, TWIN)}/body/*/state"


def space_of(fleet: str, sender: str) -> str:
    """Everything ``sender`` may publish: what a secured fleet's ACL grants its certificate."""
    return f"{fleet_root(fleet)}/{FROM}/{_check('sender', sender)}/**"


def _from(fleet: str, sender: str) -> str:
    return f"{fleet_root(fleet)}/{FROM}/{_check('sender', sender)}"


def _any(fleet: str) -> str:
    return f"{fleet_root(fleet)}/{FROM}/*"


def alive(fleet: str, robot: str) -> str:
    return f"{_from(fleet, robot)}/alive"


def alive_all(fleet: str) -> str:
    return f"{_any(fleet)}/alive"


def caps(fleet: str, robot: str) -> str:
    return f"{_from(fleet, robot)}/caps"


def caps_all(fleet: str) -> str:
    return f"{_any(fleet)}/caps"


def contracts(fleet: str, robot: str) -> str:
    return f"{_from(fleet, robot)}/contracts"


def contracts_all(fleet: str) -> str:
    return f"{_any(fleet)}/contracts"


def inbox(fleet: str, sender: str, robot: str) -> str:
    """A message from ``sender`` to ``robot``."""
    return f"{_from(fleet, sender)}/to/{_check('robot', robot)}"


def inbox_of(fleet: str, robot: str) -> str:
    """What ``robot`` subscribes to: messages to it from anyone."""
    return f"{_any(fleet)}/to/{_check('robot', robot)}"


def order(fleet: str, sender: str, order_id: str) -> str:
    return f"{_from(fleet, sender)}/order/{_check('order', order_id)}"


def order_all(fleet: str) -> str:
    return f"{_any(fleet)}/order/*"


def news(fleet: str, sender: str, order_id: str) -> str:
    return f"{_from(fleet, sender)}/news/{_check('order', order_id)}"


def news_all(fleet: str) -> str:
    return f"{_any(fleet)}/news/*"


def sender_of(key: str) -> str | None:
    """The principal a ``tn/<fleet>/from/<sender>/...`` key names, else None."""
    parts = key.split("/")
    return parts[3] if len(parts) >= 5 and parts[0] == ROOT and parts[2] == FROM else None


def robot_of(key: str) -> str | None:
    """The robot a liveliness token or contracts key belongs to (its sender), else None."""
    return sender_of(key)


def twin_cmd(fleet: str, robot: str) -> str:
    return f"{_from(fleet, robot)}/drive"


def twin_cmd_all(fleet: str) -> str:
    return f"{_any(fleet)}/drive"


def twin_state(fleet: str, robot: str) -> str:
    return f"{_from(fleet, TWIN)}/body/{_check('robot', robot)}/state"


def twin_event(fleet: str, robot: str) -> str:
    return f"{_from(fleet, TWIN)}/body/{_check('robot', robot)}/event"


def twin_alive(fleet: str) -> str:
    """The twin's liveliness token: not under ``alive``, so no election counts it."""
    return f"{_from(fleet, TWIN)}/up"


def twin_clock(fleet: str) -> str:
    return f"{_from(fleet, TWIN)}/clock"
