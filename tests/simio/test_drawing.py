"""mission.png: labels never overlap; the whole map unless the run covers a small part of it,
and then the image says it is cropped."""
from __future__ import annotations

import itertools

import numpy as np

from mission.drawing import _Canvas, _overlap
from planning.maps import OccupancyGrid


def grid(w_m: float, h_m: float, res: float = 0.1) -> OccupancyGrid:
    w, h = int(w_m / res), int(h_m / res)
    occ = np.zeros((h, w), bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid(resolution=res, origin=(0.0, 0.0), occupied=occ, free=~occ)


def test_labels_at_one_place_do_not_overlap():
    cv = _Canvas(grid(20, 10), np.array([[2.0, 2.0], [18.0, 8.0]]))
    for i in range(12):
        cv.text(10.0, 5.0 + 0.01 * i, f"T{i} passed", (0, 0, 0), 0.35)
    assert len(cv.labels) == 12
    for a, b in itertools.combinations(cv.labels, 2):
        assert not _overlap(a, b), (a, b)


def test_whole_map_unless_the_run_is_a_small_part_of_it():
    most = _Canvas(grid(30, 15), np.array([[3.0, 12.0], [28.0, 7.0], [4.5, 9.5]]))
    assert most.cropped is None
    assert most.img.shape[1] >= 30 / 0.1  # every column of the map
    big = _Canvas(grid(100, 80), np.array([[10.0, 10.0], [15.0, 14.0]]))
    x0, x1, y0, y1 = big.cropped
    assert x0 <= 10.0 - 3.0 and x1 >= 15.0 + 3.0 and y0 <= 7.0 and y1 >= 17.0
    assert x1 - x0 < 40 and y1 - y0 < 40


def test_a_cropped_image_says_so(tmp_path, monkeypatch):
    import cv2

    import mission.drawing as drawing
    from mission.scenario import Scenario
    from planning.geometry import Pose2D

    titles = []
    real = drawing._with_legend
    monkeypatch.setattr(drawing, "_with_legend", lambda img, title: titles.append(title) or real(img, title))
    sc = Scenario(start=Pose2D(10.0, 10.0, 0.0), goal=Pose2D(14.0, 12.0, 0.0))
    traj = np.array([[0.0, 10.0, 10.0, 0.0], [1.0, 11.0, 9.0, 0.0]])
    drawing.draw_mission(tmp_path / "m.png", sc, grid(100, 80), traj, traj[:, 1:3], None)
    wide = Scenario(start=Pose2D(1.0, 1.0, 0.0), goal=Pose2D(11.0, 9.0, 0.0))
    drawing.draw_mission(tmp_path / "w.png", wide, grid(12, 10), traj, traj[:, 1:3], None)
    assert "map cropped to the part around the run: x " in titles[0].splitlines()[1]
    assert len(titles[1].splitlines()) == 1 and "cropped" not in titles[1]
    assert cv2.imread(str(tmp_path / "m.png")) is not None
