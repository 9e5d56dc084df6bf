"""Chaos testing: faults on a schedule, named scenarios, an independent invariant observer.

* :mod:`.faults`: process and network faults as values (``stop:contractor@settled/6``),
  and journal corruption; message faults (delay, duplicate, reorder, drop per kind) are
  :mod:`tendernet.protocol.faults`, applied by the bus of each agent;
* :mod:`.scenarios`: the named scenarios of ``tendernet chaos``;
* :mod:`.observer`: the invariant (every job of every accepted order held by exactly one
  live robot, or completed once, or unassignable), checked from what the robots'
  contracts queryables answer, with none of the agents' own logic;
* :mod:`.netns`: one Linux network namespace per robot host, joined by a bridge;
* :mod:`.campaign`: one seeded run of a scenario, many runs, the table.
"""
