"""``python -m tendernet.agent``: the ``tendernet`` command line (what the supervisor spawns)."""

from tendernet.agent.cli import _entry

if __name__ == "__main__":
    _entry()
