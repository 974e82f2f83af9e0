"""Behaviours of the mission tree (py_trees). They talk only to the blackboard and the robot port."""
