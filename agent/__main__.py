"""``python -m tendernet.agent``: the ``tendernet`` command line (what the supervisor spawns).

Nothing is imported at module level: an agent process (``agent ...``) starts through the
lean :func:`~tendernet.agent.runtime.entry.fast_agent` without the Typer app, and a
worker process spawned by an agent (:mod:`tendernet.agent.runtime.improver`), which
imports this module under another name, loads nothing it does not need.
"""

if __name__ == "__main__":
    import sys

    if sys.argv[1:2] == ["agent"]:
        from tendernet.agent.runtime.entry import fast_agent_exit

        code = fast_agent_exit(sys.argv[2:])
        if code is not None:
            sys.exit(code)
    from tendernet.agent.cli import _entry

    _entry()
