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


@pytest.mark.parametrize("huber", [0.05, 1e-12, 0.3, 0.0])
def test_huber_weights_are_the_textbook_ones_bit_for_bit(huber):
    """huber / max(a, huber) gives exactly the weights of the textbook form (1 within huber,
    huber / a beyond, 0 for outliers), so the refinement is unchanged to the last bit."""
    from localization.refine import huber_weights

    rng = np.random.default_rng(2)
    a = np.concatenate([rng.uniform(0.0, 0.4, 2000), [0.0, huber, np.nextafter(huber, 1.0), 1e-13]])
    inl = rng.random(a.size) < 0.9
    with np.errstate(divide="ignore", invalid="ignore"):
        want = np.where(inl, np.where(a <= huber, 1.0, huber / np.maximum(a, 1e-12)), 0.0)
        got = huber_weights(a, inl, huber)
    assert np.array_equal(got, want, equal_nan=True)
