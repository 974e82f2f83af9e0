"""Local scan-to-map refinement (Gauss-Newton on the distance field)."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.localization.loc_helpers import asymmetric_room, lidar_pose, pose_error
from localization.field import DistanceField
from localization.raycast import simulate_scan
from localization.refine import PoseRefiner
from localization.scan import beam_endpoints_base
from planning.geometry import Pose2D


@pytest.fixture(scope="module")
def setup():
    field = DistanceField(asymmetric_room())
    return field, PoseRefiner(field)


@pytest.mark.parametrize("offset", [(0.1, -0.08, 0.05), (-0.15, 0.1, -0.08), (0.0, 0.0, 0.0)])
def test_refinement_removes_a_small_pose_error(setup, offset):
    field, refiner = setup
    truth = Pose2D(1.0, 2.0, 0.3)
    scan = simulate_scan(field, truth, lidar_pose(), noise_std=0.03, rng=np.random.default_rng(1))
    pts, _ = beam_endpoints_base(scan)
    start = Pose2D(truth.x + offset[0], truth.y + offset[1], truth.yaw + offset[2])
    res = refiner.refine(start, pts)
    assert res.accepted, res.reason
    d, a = pose_error(res.pose, truth)
    assert d < 0.015 and a < math.radians(0.5)
    assert res.inlier_fraction > 0.9


def test_refinement_refuses_implausible_results(setup):
    field, refiner = setup
    truth = Pose2D(1.0, 2.0, 0.3)
    scan = simulate_scan(field, truth, lidar_pose())
    pts, _ = beam_endpoints_base(scan)
    far = refiner.refine(Pose2D(5.5, 1.2, -2.5), pts)       # a wrong place altogether
    assert not far.accepted and far.pose == Pose2D(5.5, 1.2, -2.5)
    few = refiner.refine(truth, pts[:5])
    assert not few.accepted and few.reason == "too few beams"
