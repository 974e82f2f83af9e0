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


def _twin_rooms(box_in_second: bool):
    """Two copies of the asymmetric room side by side (the second ``width`` m east of the
    first); with ``box_in_second`` the second has one more box, 0.6 m square, at (4.6-5.2,
    1.0-1.6) of its own frame: the one thing that tells the copies apart."""
    from tests.localization.loc_helpers import StubGrid

    room = asymmetric_room()
    occ = np.hstack([room.occupied, room.occupied])
    unknown = np.hstack([room.unknown, room.unknown])
    width = room.occupied.shape[1] * room.resolution
    if box_in_second:
        ox, oy = room.origin
        ix0, ix1 = (int(round((x + width - ox) / room.resolution)) for x in (4.6, 5.2))
        iy0, iy1 = (int(round((y - oy) / room.resolution)) for y in (1.0, 1.6))
        occ[iy0:iy1, ix0:ix1] = True
        unknown[iy0:iy1, ix0:ix1] = False
    return StubGrid(occ, room.resolution, room.origin, unknown=unknown, source="twins"), width


def _relocalize(loc, drive, steps=60):
    for _ in range(steps):
        _step(loc, drive)
        if not loc.relocalizing:
            break
    return [e["type"] for e in loc.drain_events()]


def test_a_relocalization_around_a_pose_takes_the_prior_in_a_tie_with_a_twin():
    # identical twin rooms: a re-initialisation around the (right) prior commits, the twin far
    # away does not stop it (a global one would: the twin is a rival there)
    twins, width = _twin_rooms(box_in_second=False)
    drive = Drive(DistanceField(twins), Pose2D(0.5, 0.5, 0.0), np.random.default_rng(3))
    loc = MclLocalizer(twins, drive.truth, rng=4, truth=lambda: drive.truth)
    for _ in range(5):
        _step(loc, drive)
    loc.drain_events()
    prior = Pose2D(drive.truth.x + 0.3, drive.truth.y - 0.2, drive.truth.yaw + 0.1)
    assert loc.request_around(prior, 0.5, 0.3)
    events = _relocalize(loc, drive)
    assert events == ["relocalization_started", "relocalized"]
    assert loc.estimate().localized and pose_error(loc.estimate().pose, drive.truth)[0] < 0.2
    scan = drive.scan()
    assert loc._rival(drive.truth, scan) is not None and loc._better_elsewhere(drive.truth, scan) is None


def test_a_relocalization_around_a_look_alike_is_not_believed_when_the_scan_fits_elsewhere_better():
    # the robot is in the second room by its box; the prior is the same spot of the first room
    # (a silent kidnap into the twin): the filter settles on the look-alike there (the box's
    # beams are a short occluder to the health value), but the scan fits the truth clearly
    # better, so the localizer keeps relocalizing; a global re-initialisation then commits to
    # the truth, the only pose that explains the box
    twins, width = _twin_rooms(box_in_second=True)
    start = Pose2D(width + 3.6, 1.3, 0.0)
    drive = Drive(DistanceField(twins), start, np.random.default_rng(3), v=0.1, w=0.3)
    loc = MclLocalizer(twins, start, rng=4, truth=lambda: drive.truth)
    _step(loc, drive)
    loc.drain_events()
    look_alike = Pose2D(drive.truth.x - width, drive.truth.y, drive.truth.yaw)
    assert loc.request_around(look_alike, 0.2, 0.1)
    events = _relocalize(loc, drive, steps=40)
    assert "relocalization_contradicted" in events and "relocalized" not in events, events
    est = loc.estimate()
    assert loc.relocalizing and not est.localized
    assert pose_error(est.pose, drive.truth)[0] > width - 1.0, "the filter sits on the look-alike"
    assert est.health >= 0.6, "which the health value alone would have believed"
    assert loc.request_global()
    events = _relocalize(loc, drive)
    assert events[0] == "relocalization_started" and events[-1] == "relocalized", events
    assert pose_error(loc.estimate().pose, drive.truth)[0] < 0.2
