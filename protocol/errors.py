"""The root of tendernet's error types, importable without Zenoh or numpy.

Every error a user can cause (a malformed instance, fleet file or twin record, a
message that is not ours, a Zenoh endpoint that cannot be opened) derives from
:class:`TendernetError` and carries a one-line message naming what is wrong, so the
command line prints it as ``tendernet: error: ...`` and never as a traceback.
"""

from __future__ import annotations


class TendernetError(Exception):
    """Base of every error tendernet reports to a user in one line."""


class RunError(TendernetError, RuntimeError):
    """A run that failed, not a user's mistake: a wave not allocated in time, a child process
    that died.  The command line prints ``tendernet: failed: ...`` and exits with status 1."""


class BusError(TendernetError, RuntimeError):
    """Zenoh refused: a bad endpoint, a port in use, an unreadable Zenoh config (one line)."""
