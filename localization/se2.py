"""Rigid 2D transforms on :class:`planning.geometry.Pose2D` (x, y metres; yaw radians).

``compose(a, b)`` is ``a ⊕ b`` (b expressed in a's frame, result in a's parent frame);
``inverse(a)`` is ``⊖a``; ``between(a, b)`` is ``⊖a ⊕ b`` (b seen from a).
"""
from __future__ import annotations

import math

from planning.geometry import Pose2D, wrap_angle


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, wrap_angle(a.yaw + b.yaw))


def inverse(a: Pose2D) -> Pose2D:
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(-(c * a.x + s * a.y), -(-s * a.x + c * a.y), wrap_angle(-a.yaw))


def between(a: Pose2D, b: Pose2D) -> Pose2D:
    return compose(inverse(a), b)
