"""Fixtures for the sim-io tests: a small walled room, trajectory builders, run folders."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from planning.maps import OccupancyGrid


def _room() -> OccupancyGrid:
    """A 12 x 6 m room (origin (-1, -3), 0.05 m cells) with 0.15 m walls all round."""
    res = 0.05
    w, h = int(12 / res), int(6 / res)
    occ = np.zeros((h, w), dtype=bool)
    k = 3
    occ[:k, :] = occ[-k:, :] = True
    occ[:, :k] = occ[:, -k:] = True
    return OccupancyGrid.from_occupied(occ, res, origin=(-1.0, -3.0), source="room")


@pytest.fixture(scope="session")
def room() -> OccupancyGrid:
    return _room()


def polyline_trajectory(points, speed: float = 0.25, dt: float = 0.05, t0: float = 0.0,
                        backwards: bool = False) -> np.ndarray:
    """(N, 4) t, x, y, yaw samples along a polyline at constant speed; yaw along the motion
    (or against it when ``backwards``)."""
    pts = np.asarray(points, dtype=float)
    rows = []
    t = t0
    for a, b in zip(pts[:-1], pts[1:]):
        length = float(np.hypot(*(b - a)))
        n = max(1, int(round(length / (speed * dt))))
        yaw = math.atan2(b[1] - a[1], b[0] - a[0]) + (math.pi if backwards else 0.0)
        for i in range(n):
            p = a + (b - a) * i / n
            rows.append((t, p[0], p[1], yaw))
            t += dt
    rows.append((t, pts[-1][0], pts[-1][1], rows[-1][3] if rows else 0.0))
    return np.array(rows)


@pytest.fixture
def line():
    return polyline_trajectory


@pytest.fixture
def tmp_map(tmp_path: Path, room) -> Path:
    """The room written as a Nav2 map (YAML + PGM) under tmp_path."""
    from planning.maps import save_map
    return Path(save_map(room, tmp_path / "room.yaml"))
