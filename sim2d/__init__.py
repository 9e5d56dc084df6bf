"""The pymunk digital twin of the warehouse (chassis motion, arm dwell); see issue 4.

Empty until the twin lands: the planner prices straight-line or Manhattan distances
today, as the paper's section 4.2 does.
"""
