"""Planning: map I/O, costmap + inflation, global planner, and the rules of the mission.

A leaf package: it imports nothing from mission/, behaviours/ or trees/.
"""
