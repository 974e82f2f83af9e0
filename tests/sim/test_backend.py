"""SimBackend: the Robot port, kidnaps, truth-mode localization, contact, odometry,
services and determinism."""
from __future__ import annotations

import math

import numpy as np
import pytest

from behaviours.robot import GoalStatus, Robot
from localization.se2 import between
from mission.scenario import Kidnap, Obstacle
from mission.sim.backend import SimBackend
from mission.sim.kinematics import Odometry, integrate
from mission.sim.params import OdometryParams, SimParams
from planning.geometry import Pose2D
from tests.sim.worlds import backend, quiet_params, room, run_until, scenario


def test_implements_the_robot_port():
    b = backend()
    assert isinstance(b, Robot)
    assert b.now() == 0.0 and b.time == 0.0
    b.step()
    assert b.now() == pytest.approx(0.05)
    assert b.scan_summary() is not None and b.scan_summary().clearance > 0.5
    est = b.pose_estimate()
    assert est.localized and est.health == pytest.approx(1.0, abs=1e-3)
    assert b.kidnapped() is False
    assert b.take_gate_observations() == []


def test_bad_params_and_unknown_localization_mode():
    with pytest.raises(ValueError, match="dt"):
        SimBackend(scenario(), room(), SimParams(dt=0.0), 0)
    p = quiet_params()
    p.localization = "psychic"
    with pytest.raises(ValueError, match="psychic"):
        SimBackend(scenario(), room(), p, 0)


def test_sensed_kidnap_lifts_then_sets_down_and_odometry_does_not_follow():
    to = Pose2D(7.0, 1.5, math.pi / 2)
    sc = scenario(kidnaps=[Kidnap(at=1.0, to=to, sensed=True, lift_s=2.0)])
    b = backend(sc=sc)
    b.drive(0.2, 0.0)
    flags = []
    while b.time < 4.0:
        b.step()
        flags.append((round(b.time, 2), b.kidnapped(), b.true_pose))
    lifted = [t for t, k, _ in flags if k]
    assert lifted[0] == pytest.approx(1.05) and lifted[-1] == pytest.approx(3.0)
    # no motion while lifted, even though drive() is still commanded
    poses = [p for t, k, p in flags if k]
    assert all(p == poses[0] for p in poses)
    # set down facing +y; the drive command still holds
    assert b.true_pose.x == pytest.approx(7.0) and b.true_pose.y == pytest.approx(1.5 + 0.2 * 0.95, abs=0.05)
    # odometry never saw the move: the estimate is where the robot was
    assert b.odom_pose.distance_to(to) > 4.0
    est = b.pose_estimate()
    assert not est.localized and est.health < 0.01
    types = [e["type"] for e in b.drain_events()]
    assert types.count("kidnap") == 1 and types.count("kidnap_end") == 1


def test_silent_kidnap_is_an_instant_teleport_without_flag():
    to = Pose2D(7.0, 4.0, 0.0)
    sc = scenario(kidnaps=[Kidnap(at=0.5, to=to, sensed=False)])
    b = backend(sc=sc)
    run_until(b, lambda b: b.time >= 0.6, 1.0)
    assert b.true_pose == to
    assert not b.kidnapped()
    assert not b.pose_estimate().localized
    ev = [e for e in b.drain_events() if e["type"] == "kidnap"]
    assert ev and ev[0]["sensed"] is False


def test_relocalization_in_truth_mode_restores_health():
    to = Pose2D(7.0, 4.0, 1.0)
    b = backend(sc=scenario(kidnaps=[Kidnap(at=0.0, to=to, sensed=False)]))
    b.step()
    assert not b.pose_estimate().localized
    call = b.request_relocalization()
    run_until(b, lambda b: call.done, 1.0)
    assert call.status.value == "succeeded"
    est = b.pose_estimate()
    assert est.localized and est.pose.distance_to(to) < 1e-6
    # around a wrong pose: the estimate goes there and stays bad
    b2 = backend(sc=scenario(kidnaps=[Kidnap(at=0.0, to=to, sensed=False)]))
    b2.step()
    call = b2.request_relocalization(around=Pose2D(2.0, 2.0, 0.0), std_xy=0.3, std_yaw=0.3)
    run_until(b2, lambda b: call.done, 1.0)
    assert b2.pose_estimate().pose.distance_to(Pose2D(2.0, 2.0)) < 0.01 and not b2.pose_estimate().localized
    call = b2.request_relocalization(around=Pose2D(7.2, 3.9, 1.1), std_xy=0.3, std_yaw=0.3)
    run_until(b2, lambda b: call.done, 1.0)
    assert b2.pose_estimate().localized
    # injected failure: nothing changes
    b3 = backend(sc=scenario(kidnaps=[Kidnap(at=0.0, to=to, sensed=False)]))
    b3.step()
    b3.inject_service_failure("relocalization")
    call = b3.request_relocalization()
    run_until(b3, lambda b: call.done, 1.0)
    assert call.status.value == "failed" and not b3.pose_estimate().localized
    types = [e["type"] for e in b3.drain_events()]
    assert "relocalization_request" in types and "relocalization_result" in types


def test_estimate_drifts_with_odometry():
    b = backend(seed=4)
    b.drive(0.26, 0.0)
    run_until(b, lambda b: b.true_pose.x > 8.0, 60.0)
    est = b.pose_estimate()
    err = est.pose.distance_to(b.true_pose)
    assert 0.0 < err < 0.3 and est.localized


def test_odometry_noise_model():
    p = OdometryParams()
    o = Odometry(p, np.random.default_rng(0), Pose2D(0.0, 0.0, 0.0))
    assert o.update(Pose2D(0.0, 0.0, 0.0)) == Pose2D(0.0, 0.0, 0.0)   # no motion, no noise
    # drift statistics over 30 m straight: lateral error grows from the heading error
    lat, yaw = [], []
    for seed in range(60):
        o = Odometry(p, np.random.default_rng(seed), Pose2D(0.0, 0.0, 0.0))
        pose = Pose2D(0.0, 0.0, 0.0)
        for _ in range(2300):
            q = integrate(pose, 0.26, 0.0, 0.05)
            o.update(between(pose, q))
            pose = q
        lat.append(o.pose.y)
        yaw.append(o.pose.yaw)
    assert 0.1 < np.std(lat) < 0.3
    assert 0.005 < np.std(yaw) < 0.02
    # more noise with larger alphas
    loud = OdometryParams(alpha1=0.8, alpha2=0.8, alpha3=0.8, alpha4=0.8)
    o = Odometry(loud, np.random.default_rng(1), Pose2D(0.0, 0.0, 0.0))
    pose = Pose2D(0.0, 0.0, 0.0)
    for _ in range(2300):
        q = integrate(pose, 0.26, 0.0, 0.05)
        o.update(between(pose, q))
        pose = q
    assert o.pose.distance_to(pose) > 0.0


def test_driving_into_a_wall_counts_one_contact_and_stops():
    b = backend(sc=scenario(start=(9.0, 3.0, 0.0)))
    b.drive(0.26, 0.0)
    assert run_until(b, lambda b: b.contacts > 0, 10.0)
    assert b.in_contact and b.velocity == (0.0, 0.0)
    gap, _ = b.world.clearance(b.true_pose.x, b.true_pose.y, 0.17)
    assert -1e-6 < gap < 0.003          # stopped where it touches, not inside the wall
    x = b.true_pose.x
    for _ in range(40):                 # still pushing: stays, same contact episode
        b.step()
    assert b.contacts == 1 and b.true_pose.x == pytest.approx(x, abs=1e-4)
    b.drive(-0.1, 0.0)                  # away from the wall: allowed
    for _ in range(20):
        b.step()
    assert not b.in_contact and b.true_pose.x < x - 0.05
    b.drive(0.26, 0.0)                  # a second episode
    assert run_until(b, lambda b: b.contacts == 2, 10.0)
    ev = [e for e in b.drain_events() if e["type"] == "collision"]
    assert len(ev) == 2 and ev[0]["with"] == "wall"


def test_contact_with_cone_and_with_an_obstacle_that_runs_into_the_robot():
    b = backend(sc=scenario(start=(1.0, 3.0, 0.0), cones=[(1.6, 3.0, "red")]))
    b.drive(0.2, 0.0)
    assert run_until(b, lambda b: b.contacts > 0, 10.0)
    assert b.last_contact.kind == "cone"
    mover = Obstacle(circle=(5.0, 5.0, 0.3), path=((5.0, 1.0),), speed=0.4)
    b = backend(sc=scenario(start=(5.0, 3.0, 0.0), obstacles=[mover]))
    assert run_until(b, lambda b: b.contacts > 0, 10.0)   # the robot stands still
    assert b.last_contact.kind == "obstacle" and b.last_contact.index == 0
    assert b.true_pose == Pose2D(5.0, 3.0, 0.0)
    states = b.obstacle_states()
    assert states[0][0] == 0 and states[0][3] == 0.3


def test_same_seed_same_trajectory_other_seed_differs():
    mover = Obstacle(circle=(4.5, 0.6, 0.25), path=((4.5, 5.4),), speed=0.3)
    sc = scenario(cones=[(6.0, 3.4, "red"), (6.0, 2.6, "yellow")], obstacles=[mover],
                  kidnaps=[Kidnap(at=12.0, to=Pose2D(2.0, 2.0, 0.0), sensed=True, lift_s=1.0)])

    def run(seed):
        b = SimBackend(sc, room(), SimParams(localization="truth"), seed)
        b.navigate_to(Pose2D(8.0, 3.0, 0.0))
        traj = []
        for k in range(400):
            b.step()
            traj.append((b.time, b.true_pose.x, b.true_pose.y, b.true_pose.yaw))
            if k == 300:
                b.request_relocalization()
                b.navigate_to(Pose2D(8.0, 3.0, 0.0))
        return np.array(traj), b.drain_events()

    a, ea = run(11)
    b, eb = run(11)
    c, _ = run(12)
    assert np.array_equal(a, b)
    assert ea == eb
    assert not np.array_equal(a, c)


def test_events_and_plan_identity():
    b = backend()
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    b.step()
    plan = b.current_plan
    b.step()
    assert b.current_plan is plan            # unchanged plan: the same object
    run_until(b, lambda b: b.goal_state(gid).status.done, 60.0)
    ev = b.drain_events()
    assert all("t" in e and "type" in e for e in ev)
    assert b.drain_events() == []
    assert b.goal_state(gid).status is GoalStatus.SUCCEEDED


def test_localizer_hook_replaces_truth_mode():
    from behaviours.robot import PoseEstimate
    from mission.sim.backend import LOCALIZERS
    from mission.sim.localizer import Localizer, TruthLocalizer

    class Frozen:
        """A stand-in filter: reports a fixed pose, counts what it is given."""

        def __init__(self):
            self.updates, self.scans, self.requests = 0, 0, []

        def update(self, odom_delta, scan, t):
            self.updates += 1
            self.scans += scan is not None

        def estimate(self):
            return PoseEstimate(Pose2D(1.0, 2.0, 0.0), health=0.42, localized=False, stamp=0.0)

        def request_global(self):
            self.requests.append("global")
            return False

        def request_around(self, pose, std_xy, std_yaw):
            self.requests.append(("around", pose))
            return True

    f = Frozen()
    assert isinstance(f, Localizer)
    assert isinstance(TruthLocalizer(Pose2D(0, 0, 0), lambda: Pose2D(0, 0, 0)), Localizer)
    b = SimBackend(scenario(), room(), quiet_params(), 0, localizer=f)
    for _ in range(8):
        b.step()
    assert f.updates == 8 and f.scans == 2          # lidar at 5 Hz
    assert b.pose_estimate().health == 0.42
    call = b.request_relocalization()
    run_until(b, lambda b: call.done, 1.0)
    assert call.status.value == "failed" and f.requests == ["global"]
    # by name, through SimParams.localization
    LOCALIZERS["frozen-test"] = lambda backend: Frozen()
    try:
        p = quiet_params()
        p.localization = "frozen-test"
        b2 = SimBackend(scenario(), room(), p, 0)
        assert b2.pose_estimate().pose == Pose2D(1.0, 2.0, 0.0)
    finally:
        del LOCALIZERS["frozen-test"]


def test_cmd_vel_timeout_option():
    p = quiet_params()
    p.base.cmd_vel_timeout_s = 0.5
    b = backend(params=p)
    b.drive(0.2, 0.0)
    for _ in range(6):
        b.step()
    assert b.velocity[0] == pytest.approx(0.2)
    for _ in range(10):
        b.step()
    assert b.velocity[0] == 0.0       # not refreshed for 0.5 s: the base stops
