"""Behaviours of the mission tree (py_trees). They talk only to the blackboard and the robot port.

This package also owns what behaviours consume: the robot port (``robot.py``), the typed
blackboard schema (``blackboard.py``) and the config types + loader (``config.py``). It imports
only planning/, perception/ and localization/, never trees/ or mission/.
"""
