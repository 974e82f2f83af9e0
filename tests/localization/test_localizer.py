"""The backend-facing MclLocalizer: tracking, silent-kidnap verdict, relocalization cycle."""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from tests.localization.loc_helpers import Drive, asymmetric_room, pose_error
from localization.field import DistanceField
from localization.localizer import LocalizationState, MclLocalizer
from localization.se2 import between
from planning.geometry import Pose2D


def _step(loc, drive):
    before = drive.odom
    drive.step()
    loc.update(between(before, drive.odom), drive.scan(), drive.t)


def test_localizer_tracks_detects_a_silent_kidnap_and_relocalizes():
    grid = asymmetric_room()
    field = DistanceField(grid)
    start = Pose2D(0.5, 0.5, 0.0)
    drive = Drive(field, start, np.random.default_rng(1))
    loc = MclLocalizer(grid, start, rng=2, truth=lambda: drive.truth)
    first = loc.estimate()
    assert isinstance(first, LocalizationState) and first.pose == start  # dead reckoning until a scan
    for _ in range(30):
        _step(loc, drive)
        e = loc.estimate()
        assert e.localized and pose_error(e.pose, drive.truth)[0] < 0.1
    drive.truth = Pose2D(5.5, 1.2, 2.0)  # silent kidnap
    kidnap_t = drive.t
    while loc.estimate().localized and drive.t < kidnap_t + 5.0:
        _step(loc, drive)
    assert not loc.estimate().localized and drive.t - kidnap_t <= 2.0
    assert [e["type"] for e in loc.drain_events()] == ["localization_lost"]
    assert loc.request_global()
    _step(loc, drive)
    assert not loc.estimate().localized  # relocalizing until the check passes
    while loc.relocalizing and drive.t < kidnap_t + 30.0:
        _step(loc, drive)
    e = loc.estimate()
    assert e.localized
    d, a = pose_error(e.pose, drive.truth)
    assert d < 0.2 and a < math.radians(10)
    events = loc.drain_events()
    assert [ev["type"] for ev in events] == ["relocalization_started", "relocalized"]
    assert events[1]["error_xy_m"] < 0.2 and events[1]["time_to_converge_s"] > 0.0
    assert loc.log.summary()["converged"] == 1


def test_localizer_builds_the_callers_estimate_type_and_initial_pose_requests():
    @dataclass(frozen=True)
    class PoseEstimate:  # what behaviours.robot.PoseEstimate looks like
        pose: Pose2D
        health: float = 1.0
        localized: bool = True
        stamp: float = 0.0

    grid = asymmetric_room()
    field = DistanceField(grid)
    start = Pose2D(1.0, 2.0, 0.3)
    drive = Drive(field, start, np.random.default_rng(3))
    loc = MclLocalizer(grid, start, rng=4, make_estimate=PoseEstimate)
    _step(loc, drive)
    assert isinstance(loc.estimate(), PoseEstimate)
    assert loc.request_around(Pose2D(1.1, 2.1, 0.35), 0.2, 0.1)
    for _ in range(20):
        _step(loc, drive)
    e = loc.estimate()
    assert e.localized and pose_error(e.pose, drive.truth)[0] < 0.1
    assert loc.particles().shape[1] == 4


def test_a_global_relocalization_in_twin_rooms_does_not_commit_to_either():
    # two copies of the same room side by side: after a global re-initialisation the scan fits
    # both equally well, so the localizer keeps relocalizing instead of picking one
    from tests.localization.loc_helpers import StubGrid

    room = asymmetric_room()
    occ = np.hstack([room.occupied, room.occupied])
    unknown = np.hstack([room.unknown, room.unknown])
    twins = StubGrid(occ, room.resolution, room.origin, unknown=unknown, source="twins")
    field = DistanceField(twins)
    start = Pose2D(0.5, 0.5, 0.0)
    drive = Drive(field, start, np.random.default_rng(3))
    loc = MclLocalizer(twins, start, rng=4, truth=lambda: drive.truth)
    for _ in range(5):
        _step(loc, drive)
    assert loc.request_global()
    for _ in range(60):
        _step(loc, drive)
    events = [e["type"] for e in loc.drain_events()]
    assert loc.relocalizing and not loc.estimate().localized and "relocalized" not in events
    # even a filter that collapsed onto the right twin would not commit: the other is a rival
    rival = loc._rival(drive.truth, drive.scan())
    width = room.occupied.shape[1] * room.resolution
    assert rival is not None and abs(abs(rival.pose.x - drive.truth.x) - width) < 0.3
    assert abs(rival.pose.y - drive.truth.y) < 0.3
    # in the single room the truth has no rival
    single = MclLocalizer(room, drive.truth, rng=5)
    truth_a = Pose2D(drive.truth.x if drive.truth.x < width + room.origin[0] else drive.truth.x - width,
                     drive.truth.y, drive.truth.yaw)
    scan_a = Drive(DistanceField(room), truth_a, np.random.default_rng(6)).scan()
    assert single._rival(truth_a, scan_a) is None
