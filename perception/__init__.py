"""Perception: camera model, detectors, colour, depth -> gate observations, manager, overlay.

A leaf package: it imports nothing from mission/, behaviours/ or trees/ (only the shared
rules and geometry in planning/).
"""
