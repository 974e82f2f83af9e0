"""Small hand-made worlds for the simulator tests (map frame, metres, 0.05 m cells)."""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from mission.scenario import Kidnap, Obstacle, Scenario
from mission.sim.backend import SimBackend
from mission.sim.params import SimParams
from planning.geometry import Pose2D
from planning.maps import OccupancyGrid
from planning.rules import Cone

RES = 0.05


def room(width_m: float = 10.0, height_m: float = 6.0, walls: Sequence[tuple] = (),
         origin=(0.0, 0.0)) -> OccupancyGrid:
    """A rectangular room with one-cell outer walls, plus extra wall boxes (xmin, ymin, xmax, ymax)
    filled as occupied cells (cell centres inside the box)."""
    w, h = int(round(width_m / RES)), int(round(height_m / RES))
    occ = np.zeros((h, w), dtype=bool)
    occ[0, :] = occ[-1, :] = True
    occ[:, 0] = occ[:, -1] = True
    xs = origin[0] + (np.arange(w) + 0.5) * RES
    ys = origin[1] + (np.arange(h) + 0.5) * RES
    for x0, y0, x1, y1 in walls:
        ix = (xs >= x0) & (xs <= x1)
        iy = (ys >= y0) & (ys <= y1)
        occ[np.ix_(iy, ix)] = True
    return OccupancyGrid.from_occupied(occ, RES, origin)


def scenario(start=(1.0, 3.0, 0.0), goal=(8.0, 3.0, 0.0), cones: Sequence[tuple] = (),
             obstacles: Sequence[Obstacle] = (), kidnaps: Sequence[Kidnap] = ()) -> Scenario:
    return Scenario(start=Pose2D(*start), goal=Pose2D(*goal),
                    cones=[Cone(x, y, c) for x, y, c in cones],
                    obstacles=list(obstacles), kidnaps=list(kidnaps), time_limit=300.0)


def quiet_params(**changes) -> SimParams:
    """Default params with the 'truth' localizer and no camera unless asked (faster)."""
    p = SimParams(localization="truth")
    p.camera_enabled = False
    for k, v in changes.items():
        setattr(p, k, v)
    return p


def backend(grid=None, sc=None, params=None, seed: int = 0) -> SimBackend:
    return SimBackend(sc or scenario(), grid or room(), params or quiet_params(), seed)


def run_until(b: SimBackend, pred, t_max: float) -> bool:
    """Step until ``pred(b)`` is true or sim time passes ``t_max``; returns whether it held."""
    while b.time < t_max:
        if pred(b):
            return True
        b.step()
    return bool(pred(b))


def heading(a: Pose2D, b: Pose2D) -> float:
    return math.atan2(b.y - a.y, b.x - a.x)
