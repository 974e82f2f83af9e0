"""Relocalization helpers: convergence check, attempt log, and a kidnap-relocalize cycle."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.localization.loc_helpers import Drive, asymmetric_room, pose_error
from localization.field import DistanceField
from localization.health import HealthMonitor, health_of_estimate, health_value
from localization.mcl import MonteCarloLocalization
from localization.relocalization import (ConvergenceCheck, ConvergenceParams, RelocalizationLog,
                                         start_relocalization)
from planning.geometry import Pose2D


def test_convergence_needs_health_and_spread_held_for_a_while():
    chk = ConvergenceCheck(ConvergenceParams(min_health=0.6, max_sigma_xy=0.15, hold_s=1.0))
    assert not chk.update(0.0, 0.9, 0.5, 0.05)     # spread too large
    assert not chk.update(0.2, 0.3, 0.05, 0.05)    # health too low
    assert not chk.update(0.4, None, 0.05, 0.05)   # no health value
    assert not chk.update(0.6, 0.9, 0.05, 0.05, cluster_weight=0.5)  # multimodal
    assert not chk.update(0.8, 0.9, 0.05, 0.05)
    assert not chk.update(1.4, 0.9, 0.05, 0.05)    # held 0.6 s
    assert chk.update(1.8, 0.9, 0.05, 0.05)        # held 1.0 s
    assert chk.converged_at == pytest.approx(1.8)
    chk.reset()
    assert not chk.converged


def test_log_records_time_to_converge_and_events():
    log = RelocalizationLog()
    log.start(10.0, "kidnap", sensed=True)
    log.converged(17.5, Pose2D(1.0, 2.0, 0.1), truth=Pose2D(1.1, 2.0, 0.15))
    log.start(30.0, "silent_kidnap", sensed=False)
    log.start(31.0, "silent_kidnap", sensed=False)   # supersedes the open one
    log.converged(40.0, Pose2D(0.0, 0.0, 0.0))
    assert [a.time_to_converge for a in log.attempts] == [pytest.approx(7.5), None, pytest.approx(9.0)]
    ev = log.events()
    assert [e["type"] for e in ev] == ["relocalized", "relocalization_failed", "relocalized"]
    assert ev[0]["error_xy_m"] == pytest.approx(0.1, abs=1e-4)
    s = log.summary()
    assert s["attempts"] == 3 and s["converged"] == 2 and s["failed"] == 1
    assert s["median_s"] == pytest.approx(8.25)
    assert log.converged(50.0, Pose2D(0, 0, 0)) is None  # nothing open


def test_kidnap_then_global_relocalization_converges():
    grid = asymmetric_room()
    field = DistanceField(grid)
    mcl = MonteCarloLocalization(grid, rng=1, distance_field=field)
    drive = Drive(field, Pose2D(0.5, 0.5, 0.0), np.random.default_rng(2))
    mcl.init_pose(drive.truth, 0.1, 0.05)
    mon, chk, log = HealthMonitor(), ConvergenceCheck(), RelocalizationLog()
    for _ in range(20):
        mcl.update(drive.odom, drive.scan())
        drive.step()
    # sensed kidnap: set down elsewhere, the tree asks for a global relocalization
    drive.truth = Pose2D(5.0, 1.3, 2.5)
    log.start(drive.t, "kidnap", sensed=True)
    start_relocalization(mcl, scan=drive.scan())
    mon.reset(localized=False)
    while drive.t < 60.0 and not chk.converged:
        scan = drive.scan()
        mcl.update(drive.odom, scan)
        est = mcl.pose_at(drive.odom)
        e = mcl.estimate
        mon.update(drive.t, health_of_estimate(field, e, est, scan))
        if chk.update_from_estimate(drive.t, mon.smoothed, e):
            log.converged(drive.t, est, truth=drive.truth)
        drive.step()
    a = log.attempts[-1]
    assert a.converged_at is not None
    assert a.time_to_converge < 15.0
    assert a.error_xy < 0.2 and a.error_yaw < math.radians(10)


def test_relocalization_around_a_hint():
    grid = asymmetric_room()
    mcl = MonteCarloLocalization(grid, rng=3)
    hint = Pose2D(2.0, 2.0, 1.0)
    start_relocalization(mcl, around=hint, std_xy=0.2, std_yaw=0.1)
    assert mcl.x.mean() == pytest.approx(2.0, abs=0.03)
    assert np.std(mcl.x) == pytest.approx(0.2, rel=0.1)
    start_relocalization(mcl)  # global: waits for the next scan
    assert mcl.initialized
