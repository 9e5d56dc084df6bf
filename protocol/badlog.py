"""Counting and logging bad messages by what a sender cannot forge: the key they came on.

The agent used to log "once per sender and kind", with the sender named *inside* the
payload: a forger names a new sender each time, so 10^4 bad messages wrote 9,984
warning lines (issue 9) and grew the counter by as many entries.  Here:

* the counter is keyed on the Zenoh key expression the sample arrived on plus the
  claimed kind (a key is what the fleet's ACL binds to a certificate, so once senders
  are authenticated it names who spoke), and it holds at most :data:`MAX_TRACKED`
  entries: the rest are counted under :data:`OTHER`, so a flood of invented keys cannot
  grow memory;
* warning lines are rate-limited: at most one per key every :data:`WARN_EVERY_S`, and at
  most :data:`WARN_CAP_PER_WINDOW` in all per :data:`WINDOW_S`; whatever was held back
  is reported in one summary line per window (the counts, the keys with most);
* :meth:`BadMessages.by_key` is what the agent puts in its ``Contracts`` answer
  (``bad_in``), so ``status`` and any feeder can see the counts without reading logs.

Time comes from the caller (the agent's clock), so the limits are testable.
"""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field

MAX_TRACKED = 256  # distinct (key, kind) counters; beyond, counted under OTHER
OTHER = "(other keys)"
KEY_MAX = 200  # characters of a key expression kept (a key can be long; the line stays short)
WARN_EVERY_S = 10.0  # at most one warning line per key this often
WINDOW_S = 60.0  # the global cap's window, and how often a summary of what was held back is logged
WARN_CAP_PER_WINDOW = 20  # warning lines per window, all keys together
SUMMARY_TOP = 5  # keys named in a summary line


@dataclass
class BadMessages:
    """Counters and a rate-limited log of bad messages, keyed on (key expression, kind)."""

    log: logging.Logger
    what: str = "dropping bad message"  # the line's opening words (the refusals log reuses this class)
    counts: Counter[tuple[str, str]] = field(default_factory=Counter)
    total: int = 0
    lines: int = 0  # warning lines written (tests and the summary read it)
    _last_warn: dict[str, float] = field(default_factory=dict)
    _window_start: float | None = None
    _window_lines: int = 0
    _held_back: Counter[str] = field(default_factory=Counter)  # per key, since the window began

    def _slot(self, key: str, kind: str) -> tuple[str, str]:
        slot = (key[:KEY_MAX], kind[:32])
        if slot in self.counts or len(self.counts) < MAX_TRACKED - 1:  # + OTHER: MAX_TRACKED in all
            return slot
        return (OTHER, "?")

    def record(self, key: str, kind: str, sender: str, why: object, now: float) -> None:
        """Count one bad message; log it unless the rate limits say it was said recently.

        ``sender`` is only shown in the line (it is what the payload claims), never a key.
        """
        self.total += 1
        slot = self._slot(key, kind)
        self.counts[slot] += 1
        self._roll(now)
        last = self._last_warn.get(slot[0])
        if (last is not None and now - last < WARN_EVERY_S) or self._window_lines >= WARN_CAP_PER_WINDOW:
            self._held_back[slot[0]] += 1
            return
        if len(self._last_warn) >= MAX_TRACKED and slot[0] not in self._last_warn:
            self._last_warn.pop(next(iter(self._last_warn)))  # bounded: forget the oldest key
        self._last_warn[slot[0]] = now
        self._window_lines += 1
        self.lines += 1
        text = " ".join(str(why).split())[:300]
        self.log.warning("%s (%s claiming to be from %s, on %s; %d from this key so far): %s",
                         self.what, kind[:32], sender[:64], slot[0], self.counts[slot], text)

    def _roll(self, now: float) -> None:
        if self._window_start is None:
            self._window_start = now
        if now - self._window_start < WINDOW_S:
            return
        self.summary()
        self._window_start, self._window_lines = now, 0

    def summary(self) -> None:
        """One line for what the limits held back since the window began (nothing if nothing)."""
        held = sum(self._held_back.values())
        if held:
            top = ", ".join(f"{k} x{n}" for k, n in self._held_back.most_common(SUMMARY_TOP))
            self.log.warning("%d more bad messages on %d keys not logged one by one (%d bad in all); most: %s",
                             held, len(self._held_back), self.total, top)
            self.lines += 1
            self._held_back.clear()

    def tick(self, now: float) -> None:
        """Let the window roll even when no bad message arrives (the summary is not delayed)."""
        if self._window_start is not None:
            self._roll(now)

    def by_key(self) -> dict[str, int]:
        """Counts per key expression (kinds summed), for the Contracts answer: at most MAX_TRACKED."""
        out: Counter[str] = Counter()
        for (key, _kind), n in self.counts.items():
            out[key] += n
        return dict(out)
