#!/usr/bin/env python3
"""Render the sample RGB + depth pair that ``cone-mission detect`` is shown on in the README.

    python scripts/make_detect_sample.py [OUT_DIR]   (default mission/data/samples)

The bundled default mission's first gate (red left, yellow right) seen by the simulated OAK-D
from 1.8 m in front of it: ``gate_rgb.png`` (400 x 400 BGR preview) and ``gate_depth.png``
(1280 x 720 uint16 depth in mm, aligned to the RGB), rendered by mission.sim.render with a
fixed noise seed, so the files are the same on every run.
"""
from __future__ import annotations

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import cv2  # noqa: E402
import numpy as np  # noqa: E402

from mission.scenario import default_scenario  # noqa: E402
from mission.sim.render import render_rgbd  # noqa: E402
from perception.camera import CameraModel  # noqa: E402
from planning.geometry import Pose2D  # noqa: E402
from planning.maps import default_map_path, load_map  # noqa: E402

#: where the robot stands: 1.8 m west of gate 1 (cones at x = 11.0, y = 12.5 / 13.5), facing east
POSE = Pose2D(9.2, 13.0, 0.0)


def main(argv: list[str]) -> int:
    out = Path(argv[0]) if argv else ROOT / "mission" / "data" / "samples"
    out.mkdir(parents=True, exist_ok=True)
    scenario = default_scenario()
    grid = load_map(scenario.map_path or default_map_path())
    obstacles = [("box", tuple(o.box)) for o in scenario.obstacles if o.box is not None]
    bgr, depth = render_rgbd(grid, scenario.cones, obstacles, POSE, CameraModel(), np.random.default_rng(0))
    cv2.imwrite(str(out / "gate_rgb.png"), bgr)
    cv2.imwrite(str(out / "gate_depth.png"), depth.astype(np.uint16))
    print(f"wrote {out / 'gate_rgb.png'} {bgr.shape} and {out / 'gate_depth.png'} {depth.shape}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
