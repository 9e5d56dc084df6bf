"""The pymunk digital twin of the warehouse.

``layout`` (data files of shelves and zones), ``roadmap`` (shortest collision-free
paths), ``world`` (robot bodies, arm dwell, contacts, the ground-truth log), ``server``
(the twin as its own process over Zenoh), ``replay`` (frames, GIF, Gantt chart).
"""
