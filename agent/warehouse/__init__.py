"""The warehouse of section 4.3: goods, where they are stored, customer orders, and the jobs they become.

* :mod:`.catalogue`: the goods (a data file a user can edit, ``data/catalogue.json``);
* :mod:`.storage`: classified storage on a layout (each SKU's pick point, the drop-off stations);
* :mod:`.generate`: seeded customer orders with the paper's category mix;
* :mod:`.route`: the shortest internal route of one job (a small path TSP with a fixed end);
* :mod:`.jobs`: orders -> multi-stop jobs (``Task`` with ``stops``), split by payload and tote,
  and their lower bound;
* :mod:`.experiment`, :mod:`.figures`: the paper's Figure 13;
* :mod:`.shiftrun`: ``tendernet run ORDERS.jsonl``, a whole shift on a twin and a fleet of
  its own.

The last two are applications (the runtime imports neither, tests/unit/test_architecture.py);
the others are pure, and the runtime feeds a running fleet with them (agent/runtime/shift.py).

The order file format is :mod:`tendernet.protocol.orders` (docs/order-format.md).
"""
