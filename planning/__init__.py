"""Planning: map I/O, costmap + inflation, global planner, and the rules of the mission.

The lowest floor: it imports no other package of the project. ``errors.py`` holds the
project's input-error root (``InputError``).
"""
