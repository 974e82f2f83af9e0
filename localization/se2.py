"""Rigid 2D transforms (SE(2)) on :class:`planning.geometry.Pose2D` (x, y metres; yaw radians).

The project's one SE(2) module: localization/ and the simulator (mission/sim/) use it.
``compose(a, b)`` is ``a ⊕ b`` (b expressed in a's frame, result in a's parent frame);
``inverse(a)`` is ``⊖a``; ``between(a, b)`` is ``⊖a ⊕ b`` (b seen from a, e.g. the
odometry increment from pose a to pose b in a's body frame).
"""
from __future__ import annotations

import math

from planning.geometry import Pose2D, wrap_angle


def compose(a: Pose2D, b: Pose2D) -> Pose2D:
    """a ⊕ b: pose b given in a's frame, expressed in a's parent frame."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(a.x + c * b.x - s * b.y, a.y + s * b.x + c * b.y, wrap_angle(a.yaw + b.yaw))


def inverse(a: Pose2D) -> Pose2D:
    """⊖a: the parent frame seen from a."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    return Pose2D(-(c * a.x + s * a.y), -(-s * a.x + c * a.y), wrap_angle(-a.yaw))


def between(a: Pose2D, b: Pose2D) -> Pose2D:
    """⊖a ⊕ b: pose b expressed in a's frame (computed directly, without an inverse)."""
    c, s = math.cos(a.yaw), math.sin(a.yaw)
    dx, dy = b.x - a.x, b.y - a.y
    return Pose2D(c * dx + s * dy, -s * dx + c * dy, wrap_angle(b.yaw - a.yaw))
