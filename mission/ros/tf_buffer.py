"""A small TF buffer for where tf2_ros is missing (this project's CI): pure Python + numpy.

Owns: storing transforms received on ``/tf`` (time-stamped, kept ``cache_s`` seconds) and
``/tf_static`` (timeless), and looking up the transform between two frames of one tree at a
time, interpolating each edge (linear translation, slerp rotation). On robots tf2_ros is used
instead (see :mod:`mission.ros.adapter`); this class follows its semantics for what the adapter
needs: ``lookup(target, source, t)`` returns the pose of ``source`` in ``target``.

Transforms are ``(translation xyz, quaternion xyzw)`` tuples, metres; times are seconds of the
ROS clock. This module imports no ROS package.
"""
from __future__ import annotations

import bisect
import math
import threading
from dataclasses import dataclass
from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

from planning.geometry import Pose2D


@dataclass(frozen=True)
class Transform:
    """Pose of a child frame in its parent: translation (m) and unit quaternion (x, y, z, w)."""

    translation: Tuple[float, float, float]
    rotation: Tuple[float, float, float, float]
    stamp: float = 0.0

    @property
    def yaw(self) -> float:
        """Heading about z (rad) of the rotation."""
        return yaw_of_quaternion(self.rotation)

    def pose2d(self) -> Pose2D:
        """The planar part: x, y (m) and yaw (rad) of the child frame in its parent."""
        return Pose2D(self.translation[0], self.translation[1], self.yaw)


def yaw_of_quaternion(q: Sequence[float]) -> float:
    """Yaw (rad) of a quaternion (x, y, z, w)."""
    x, y, z, w = q
    return math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))


def quaternion_of_yaw(yaw: float) -> Tuple[float, float, float, float]:
    """Quaternion (x, y, z, w) of a rotation by ``yaw`` (rad) about z."""
    return (0.0, 0.0, math.sin(yaw / 2.0), math.cos(yaw / 2.0))


def _qmul(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    ax, ay, az, aw = a
    bx, by, bz, bw = b
    return np.array([aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw,
                     aw * bw - ax * bx - ay * by - az * bz])


def _qconj(q: np.ndarray) -> np.ndarray:
    return np.array([-q[0], -q[1], -q[2], q[3]])


def _rotate(q: np.ndarray, v: np.ndarray) -> np.ndarray:
    p = np.array([v[0], v[1], v[2], 0.0])
    return _qmul(_qmul(q, p), _qconj(q))[:3]


def _slerp(a: np.ndarray, b: np.ndarray, s: float) -> np.ndarray:
    dot = float(np.dot(a, b))
    if dot < 0.0:
        b, dot = -b, -dot
    if dot > 0.9995:
        q = a + s * (b - a)
        return q / np.linalg.norm(q)
    th = math.acos(min(1.0, dot))
    return (math.sin((1 - s) * th) * a + math.sin(s * th) * b) / math.sin(th)


class _Edge:
    """History of one parent->child transform, sorted by time."""

    def __init__(self, parent: str, static: bool):
        self.parent = parent
        self.static = static
        self.times: List[float] = []
        self.values: List[Tuple[np.ndarray, np.ndarray]] = []

    def insert(self, t: float, trans: np.ndarray, rot: np.ndarray, cache_s: float) -> None:
        if self.static:
            self.times, self.values = [t], [(trans, rot)]
            return
        i = bisect.bisect_right(self.times, t)
        if i > 0 and self.times[i - 1] == t:
            self.values[i - 1] = (trans, rot)
        else:
            self.times.insert(i, t)
            self.values.insert(i, (trans, rot))
        horizon = self.times[-1] - cache_s
        drop = bisect.bisect_left(self.times, horizon)
        if drop > 0:
            del self.times[:drop]
            del self.values[:drop]

    def at(self, t: Optional[float], tolerance: float) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        if not self.times:
            return None
        if self.static or t is None:
            return self.values[-1]
        i = bisect.bisect_left(self.times, t)
        if i < len(self.times) and self.times[i] == t:
            return self.values[i]
        if i == 0:
            return self.values[0] if self.times[0] - t <= tolerance else None
        if i == len(self.times):
            return self.values[-1] if t - self.times[-1] <= tolerance else None
        t0, t1 = self.times[i - 1], self.times[i]
        (p0, q0), (p1, q1) = self.values[i - 1], self.values[i]
        s = (t - t0) / (t1 - t0)
        return p0 + s * (p1 - p0), _slerp(q0, q1, s)

    @property
    def latest(self) -> Optional[float]:
        return None if self.static or not self.times else self.times[-1]


class SimpleTfBuffer:
    """TF tree from /tf and /tf_static messages; thread-safe.

    cache_s:     how long dynamic transforms are kept (s; tf2's default is 10 s, >= 2 s needed
                 for images with 0.8 s latency)
    tolerance_s: how far a lookup time may lie outside an edge's history and still use its
                 nearest transform (s)
    """

    def __init__(self, cache_s: float = 10.0, tolerance_s: float = 0.1):
        self.cache_s = cache_s
        self.tolerance_s = tolerance_s
        self._edges: Dict[str, _Edge] = {}  # by child frame
        self._lock = threading.Lock()

    def set_transform(self, parent: str, child: str, t: float, translation: Sequence[float],
                      rotation: Sequence[float], static: bool = False) -> None:
        """Record the pose of ``child`` in ``parent`` at time ``t`` (s)."""
        parent, child = parent.lstrip("/"), child.lstrip("/")
        q = np.asarray(rotation, dtype=float)
        n = float(np.linalg.norm(q))
        if not math.isfinite(n) or n < 1e-9 or not all(math.isfinite(v) for v in translation):
            raise ValueError(f"bad transform {parent}->{child}")
        with self._lock:
            edge = self._edges.get(child)
            if edge is None or edge.parent != parent or edge.static != static:
                edge = self._edges[child] = _Edge(parent, static)
            edge.insert(float(t), np.asarray(translation, dtype=float), q / n, self.cache_s)

    def _chain(self, frame: str) -> List[str]:
        chain = [frame]
        while frame in self._edges and len(chain) < 64:
            frame = self._edges[frame].parent
            chain.append(frame)
        return chain

    def _to_root(self, chain: Sequence[str], t: Optional[float]) -> Optional[Tuple[np.ndarray, np.ndarray]]:
        """Pose of chain[0] in chain[-1] (composing child->parent edges)."""
        p, q = np.zeros(3), np.array([0.0, 0.0, 0.0, 1.0])
        for child in chain[:-1]:
            v = self._edges[child].at(t, self.tolerance_s)
            if v is None:
                return None
            ep, eq = v
            p = ep + _rotate(eq, p)
            q = _qmul(eq, q)
        return p, q

    def latest_common_time(self, target: str, source: str) -> Optional[float]:
        """Newest time at which every dynamic edge between the frames has data (None: all static)."""
        with self._lock:
            return self._common_time(target.lstrip("/"), source.lstrip("/"))

    def _common_time(self, target: str, source: str) -> Optional[float]:
        ca, cb = self._chain(source), self._chain(target)
        common = set(ca) & set(cb)
        if not common:
            return None
        latest = [self._edges[f].latest for f in ca + cb if f in self._edges and f not in common]
        latest = [t for t in latest if t is not None]
        return min(latest) if latest else None

    def lookup(self, target: str, source: str, t: Optional[float] = None) -> Optional[Transform]:
        """Pose of frame ``source`` in frame ``target`` at time ``t`` (None: latest common time).

        Returns None when the frames are not connected or have no data near ``t``.
        """
        target, source = target.lstrip("/"), source.lstrip("/")
        with self._lock:
            ca, cb = self._chain(source), self._chain(target)
            common = [f for f in ca if f in set(cb)]
            if not common:
                return None
            root = common[0]
            ca, cb = ca[:ca.index(root) + 1], cb[:cb.index(root) + 1]
            when = self._common_time(target, source) if t is None else t
            a = self._to_root(ca, when)
            b = self._to_root(cb, when)
            if a is None or b is None:
                return None
            (pa, qa), (pb, qb) = a, b
            qbi = _qconj(qb)
            p = _rotate(qbi, pa - pb)
            q = _qmul(qbi, qa)
            return Transform(tuple(float(v) for v in p), tuple(float(v) for v in q),
                             float(when) if when is not None else 0.0)
