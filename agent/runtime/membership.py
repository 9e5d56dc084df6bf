"""Who is in the fleet, as one robot sees it: liveliness tokens, announcements, isolation.

The agent's view of its peers, kept in one place: which robots are live (their Zenoh
liveliness tokens), what each announced last (:class:`Capabilities`), whether this robot
ever met a peer or is cut off (ISOLATED), and the two watches that find a stale view:

* BLIND: a robot of the fleet file believed gone keeps announcing itself
  (:data:`BLIND_S`): this session's liveliness view is stale (a healed link can leave it so);
* MUTE: a robot live by its token has not announced itself for :data:`MUTE_ANNOUNCES`
  periods and does not answer a direct query: the link to it is dead although this
  session keeps its token (Zenoh 1.10.2 after a healed split, partition-half).

Either way the agent opens its session again; meanwhile (RESYNC) the live set is rebuilt
from the new session's tokens, and a robot not seen again within the window is gone.
This module decides; the agent loop (runtime/agent.py) acts: it reopens the bus, tells
the tenderers, elects.  Nothing here sends or reads a clock.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import NamedTuple

from tendernet.protocol.messages import Capabilities

log = logging.getLogger("tendernet.agent")

# An agent whose fleet file names other robots and that has seen none of them this long
# after joining is misconfigured or cut off (wrong endpoints, a certificate whose
# subjectAltName is not the dialled address, an ACL that filters it): it says so and does
# not tender alone (issue 9: the secure setup used to fail silently, as split brain).
ISOLATION_WARN_S = 10.0
# After a reopen the live set is rebuilt for this long (or the lease, if longer): a robot
# not seen again in this time is taken as gone (it died meanwhile).
RESYNC_S = 2.0
# A robot of the fleet file this robot believes gone, but whose announcements keep coming
# for this long, proves this robot's liveliness view stale: it opens its session again as
# after a pause, at most once per BLIND_REOPEN_EVERY_S.  Announcements come every
# announce_s (2 s) and at once on a change.
BLIND_S = 3.0
BLIND_REOPEN_EVERY_S = 10.0
# A robot whose token is still seen here but which has not announced itself for this many
# announcement periods is asked for its contracts directly (a query is not lost to message
# drops); no answer means the link to it is dead.  Rate-limited with the BLIND reopen.
MUTE_ANNOUNCES = 3
MAX_STRANGERS = 64  # names of tokens outside the fleet file reported (the rest ignored silently)


class Joined(NamedTuple):
    """What a robot's token arriving changed: it was not live before; it is the first peer met."""

    new: bool
    first_peer: bool


@dataclass
class Membership:
    """One robot's view of the fleet's membership (see the module's docstring)."""

    me: str
    fleet_ids: frozenset[str]  # the robots its fleet file lists (itself included)
    announce_s: float  # the fleet's announcement period (timing.announce_s)
    live: set[str] = field(default_factory=set)
    caps: dict[str, Capabilities] = field(default_factory=dict)  # last announcement per robot
    met_peer: bool = False  # has this robot ever seen another robot's token?
    isolated: bool = False  # ... and has it said it cannot reach any (see ISOLATION_WARN_S)
    opened_at: float | None = None
    # after a reopen: (until, robots seen alive since); None when not rebuilding
    resync: tuple[float, set[str]] | None = None
    # live peer -> when it last announced itself (only peers that did: a silence is a change)
    announced: dict[str, float] = field(default_factory=dict)
    heard_unlive: dict[str, float] = field(default_factory=dict)  # robot/boot believed gone -> first heard since
    blind_reopen_at: float = -BLIND_REOPEN_EVERY_S
    namesake_said: bool = False  # a later namesake was reported (once)
    strangers: set[str] = field(default_factory=set)  # names of robot tokens not in the fleet file (said once)

    def opened(self, now: float, caps: Callable[[], Capabilities]) -> None:
        """This robot joined: it is live (its first announcement says so)."""
        self.live.add(self.me)
        self.caps[self.me] = caps()
        self.opened_at = now

    @property
    def peers(self) -> list[str]:
        """The other robots of the fleet file."""
        return sorted(self.fleet_ids - {self.me})

    @property
    def resyncing(self) -> bool:
        return self.resync is not None

    def live_caps(self) -> dict[str, Capabilities]:
        return {r: c for r, c in self.caps.items() if r in self.live}

    def positions_of_others(self) -> list[tuple[float, float]]:
        """Where the other live robots' open lists start (chargers they are likely to take)."""
        return [(c.position[0], c.position[1]) for r, c in list(self.caps.items()) if r != self.me and r in self.live]

    # --- tokens ---------------------------------------------------------------------------

    def joined(self, robot: str) -> Joined:
        """``robot``'s liveliness token arrived.  Only the robots of the fleet file are robots:
        a token under any other name (a client's, the twin's, an invented one) is no member,
        never elected, never waited for (said once per name, up to a bound)."""
        if robot not in self.fleet_ids:
            if len(self.strangers) < MAX_STRANGERS and robot not in self.strangers:
                self.strangers.add(robot)
                log.warning("a liveliness token under %s, which the fleet file lists as no robot: ignored", robot[:64])
            return Joined(False, False)
        if self.resync is not None:
            self.resync[1].add(robot)
        for life in [k for k in self.heard_unlive if k.partition("/")[0] == robot]:
            del self.heard_unlive[life]
        new = robot not in self.live
        if new:
            self.live.add(robot)
            if robot != self.me:
                log.info("robot %s is live", robot)  # (its leaving is logged too: a flapping view shows)
        first_peer = robot != self.me and not self.met_peer
        if first_peer:
            self.met_peer = True
            if self.isolated:
                self.isolated = False
                log.warning("no longer isolated: %s reached; tendering the orders held back", robot)
        return Joined(new, first_peer)

    def left(self, robot: str) -> bool:
        """``robot``'s token went away; False when that changes nothing (itself, or not live)."""
        if robot == self.me or robot not in self.live:
            return False
        self.live.discard(robot)
        self.announced.pop(robot, None)
        log.info("robot %s left", robot)
        return True

    def check_isolation(self, now: float) -> None:
        """Say ISOLATED once, if no peer of the fleet file was ever seen :data:`ISOLATION_WARN_S` after joining."""
        if self.met_peer or self.isolated:
            return
        others = self.peers
        if others and self.opened_at is not None and now - self.opened_at >= ISOLATION_WARN_S:
            self.isolated = True
            log.error("ISOLATED: reaches none of the %d peers its fleet file lists (%s) after %.0f s: check their "
                      "endpoints, that each certificate's subjectAltName is the address dialled, the CA and the "
                      "ACL; not tendering orders alone until a peer is seen", len(others),
                      ", ".join(others[:8]) + (" ..." if len(others) > 8 else ""), now - self.opened_at)

    def namesake(self, caps: Capabilities, seq_start: int) -> bool:
        """Another process announces as this robot: True if it started earlier (this one must
        stop).  Sequence numbers start at the wall clock of the start (protocol/replay.py), so
        the one that started later leaves; the earlier one says so once and goes on."""
        if caps.seq and caps.seq < seq_start:
            log.error("DUPLICATE: an agent that started earlier speaks as robot %s (its message %s): "
                      "this one stops", self.me, caps.msg_id[:64])
            return True
        if not self.namesake_said:
            self.namesake_said = True
            log.error("DUPLICATE: a second agent speaks as robot %s (message %s); it started later and "
                      "must stop", self.me, caps.msg_id[:64])
        return False

    # --- the watches for a stale view -------------------------------------------------------

    def announced_by(self, caps: Capabilities, now: float) -> bool:
        """An announcement: recorded; True if it proves this robot's view stale (BLIND: reopen).

        A robot believed gone that keeps announcing: one life of it (its message ids begin
        with its boot), so the last words of a life that ended, then a restarted one
        announcing before its token arrives, prove nothing.
        """
        robot = caps.robot
        if robot not in self.fleet_ids:
            return False  # only the fleet file's robots are kept (invented names would grow this without bound)
        self.caps[robot] = caps
        if robot in self.live and robot != self.me:  # its own silence is no dead link (it is not probed)
            self.announced[robot] = now
        if robot in self.live or robot == self.me or robot not in self.fleet_ids:
            return False
        life = f"{robot}/{caps.msg_id.rpartition('.')[0]}"
        first = self.heard_unlive.setdefault(life, now)
        if now - first < BLIND_S or now - self.blind_reopen_at < BLIND_REOPEN_EVERY_S or self.resync is not None:
            return False
        self.heard_unlive.clear()
        self.blind_reopen_at = now
        log.warning("BLIND: %s has announced itself for %.1f s but its liveliness token is not seen here: this "
                    "robot's view of the fleet is stale", robot, now - first)
        return True

    def to_probe(self, now: float, probing: Callable[[str], bool]) -> list[str]:
        """Live peers silent for :data:`MUTE_ANNOUNCES` periods and not being probed: one probe per silence."""
        if self.resync is not None:
            return []
        quiet_s = MUTE_ANNOUNCES * self.announce_s
        due = [r for r, at in sorted(self.announced.items())
               if now - at >= quiet_s and r in self.live and not probing(r)]
        for robot in due:
            self.announced[robot] = now
        return due

    def probed(self, robot: str, answered: bool, now: float) -> bool:
        """A probe ended; True if the link to ``robot`` is dead (MUTE: reopen)."""
        if answered or robot not in self.live or self.resync is not None \
                or now - self.blind_reopen_at < BLIND_REOPEN_EVERY_S:
            return False
        self.blind_reopen_at = now
        log.warning("MUTE: %s is live by its token here but has not announced itself for %.0f s and does not answer: "
                    "the link to it is dead although this session keeps its token", robot,
                    MUTE_ANNOUNCES * self.announce_s)
        return True

    # --- rebuilding the view after a reopen ----------------------------------------------------

    def rebuild(self, now: float, lease_s: float) -> None:
        """The session was opened again: who is live is rebuilt from its tokens until the window ends."""
        self.resync = (now + max(RESYNC_S, lease_s), {self.me})
        self.announced = dict.fromkeys(self.announced, now)  # silence is counted from the new session

    def rebuild_due(self, now: float) -> bool:
        return self.resync is not None and now >= self.resync[0]

    def rebuilt(self) -> list[str]:
        """The window ended: the robots not seen again (the agent takes each as gone)."""
        assert self.resync is not None
        seen = self.resync[1]
        self.resync = None
        return sorted(self.live - seen)

    def sees(self, limit: int) -> list[str]:
        return sorted(self.live)[:limit]
