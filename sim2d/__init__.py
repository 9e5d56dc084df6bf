"""The pymunk digital twin of the warehouse.

``layout`` (data files of shelves and zones), ``geometry`` (segments against boxes),
``roadmap`` (shortest collision-free paths: exact for small layouts, ``sparse`` at site
scale), ``world`` (robot bodies, arm dwell, contacts, the ground-truth log; control
vectorised through ``bodyio``), ``traffic`` (the passing rule: who waits, who makes
way, where), ``server`` (the twin as its own process over Zenoh), ``replay`` (frames,
GIF, Gantt chart), ``bench`` (``tendernet bench-twin``).
"""
