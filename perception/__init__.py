"""Perception: camera model, detectors, colour, depth -> gate observations, manager, overlay.

A leaf package: it imports only planning/ (the shared rules, geometry and errors), never
localization/, behaviours/, trees/ or mission/.
"""
