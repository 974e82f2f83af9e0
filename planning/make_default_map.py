"""Draws the project's bundled default map (planning/data/default_map.pgm + .yaml).

The layout is the project's own: 30 x 15 m at 0.05 m/cell, origin (0, 0) at the lower-left
corner, map frame, metres. Free space is drawn as rectangles; walls are the 0.15 m band
around free space (so they are closed by construction), everything else is unknown, as in a
SLAM map. Features, all asymmetric so that global localization has no twin pose:

- a hall in the west (8 x 9.2 m) with a chamfered north-west corner, a round pillar and a
  square column, a side room to its east;
- corridors: south (2.0 m wide) and north (2.0 m) running east, a middle link (1.6 m) and an
  east link (2.5 m) between them, and a 2.0 m passage from the hall down to the south
  corridor: loops hall-north-middle-south-passage and middle-north-east-south, so a
  reversed gate in any one corridor leaves a detour;
- a room off the middle link, an alcove off the south corridor, a widened bay in the north
  corridor.

Run ``python -m planning.make_default_map`` to rewrite the files; the output is
byte-for-byte deterministic (numpy only, PGM written by hand).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from planning.maps import OccupancyGrid, default_map_path, save_map

WIDTH_M = 30.0
HEIGHT_M = 15.0
RESOLUTION = 0.05
WALL_M = 0.15

# Free rectangles (xmin, ymin, xmax, ymax), metres in the map frame.
FREE_RECTS = (
    (0.6, 5.0, 8.6, 14.2),     # hall
    (2.0, 3.0, 4.0, 5.0),      # passage hall -> south corridor (2.0 m)
    (0.6, 1.0, 29.2, 3.0),     # south corridor (2.0 m)
    (8.6, 12.0, 29.2, 14.0),   # north corridor (2.0 m)
    (19.0, 11.0, 22.0, 12.0),  # bay widening the north corridor to 3.0 m
    (15.0, 3.0, 16.6, 12.0),   # middle link (1.6 m)
    (26.7, 3.0, 29.2, 12.0),   # east link (2.5 m)
    (16.6, 6.9, 17.8, 8.5),    # door middle link -> room (1.6 m)
    (17.8, 5.5, 24.5, 10.0),   # room off the middle link
    (8.6, 8.4, 9.6, 10.0),     # door hall -> side room (1.6 m)
    (9.6, 7.2, 13.4, 10.6),    # side room east of the hall
    (10.0, 3.0, 12.0, 5.6),    # alcove north of the south corridor
)
# Solid features inside free space: circles (x, y, r) and rectangles.
PILLARS = ((5.8, 11.0, 0.4),)
COLUMNS = ((2.2, 7.0, 2.8, 7.6), (22.6, 8.6, 23.4, 10.0))
HALL_CHAMFER = (0.6, 14.2, 2.0)  # NW corner (x, y) and the leg length of the cut, metres


def _cells(grid_shape, res):
    h, w = grid_shape
    xs = (np.arange(w) + 0.5) * res
    ys = (np.arange(h) + 0.5) * res
    return np.meshgrid(xs, ys)


def draw_default_map() -> OccupancyGrid:
    """The default map as an :class:`OccupancyGrid` (origin (0, 0), iy = 0 the bottom row)."""
    w = int(round(WIDTH_M / RESOLUTION))
    h = int(round(HEIGHT_M / RESOLUTION))
    x, y = _cells((h, w), RESOLUTION)
    free = np.zeros((h, w), dtype=bool)
    for x0, y0, x1, y1 in FREE_RECTS:
        free |= (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
    cx, cy, leg = HALL_CHAMFER
    free &= ~(((x - cx) + (cy - y) < leg) & (x < cx + leg) & (y > cy - leg))
    solid = np.zeros_like(free)
    for px, py, r in PILLARS:
        solid |= (x - px) ** 2 + (y - py) ** 2 <= r * r
    for x0, y0, x1, y1 in COLUMNS:
        solid |= (x >= x0) & (x < x1) & (y >= y0) & (y < y1)
    free &= ~solid
    # Walls: every non-free cell within WALL_M of a free cell (a closed band by construction).
    k = int(round(WALL_M / RESOLUTION))
    near = np.zeros_like(free)
    padded = np.pad(free, k)
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            if dx * dx + dy * dy <= k * k:
                near |= padded[k + dy:k + dy + h, k + dx:k + dx + w]
    occupied = near & ~free
    return OccupancyGrid(RESOLUTION, (0.0, 0.0), occupied, free, source="default_map")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=default_map_path(),
                    help="YAML path to write (the PGM goes beside it)")
    args = ap.parse_args(argv)
    grid = draw_default_map()
    path = save_map(grid, args.out)
    print(f"wrote {path} ({grid.width} x {grid.height} cells at {grid.resolution} m)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
