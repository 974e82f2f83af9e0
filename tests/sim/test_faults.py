"""Fault injection (the scenario's ``faults:``): each fault class does what it says, and only it."""
from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from behaviours.robot import CallStatus, GoalStatus
from mission.faults import Faults
from mission.scenario import ScenarioError, parse_scenario, scenario_to_yaml
from mission.sim.faults import FaultInjector, _Outages
from planning.geometry import Pose2D
from tests.sim.worlds import backend, quiet_params, run_until, scenario


def faulty(params=None, cones=(), **faults):
    sc = dataclasses.replace(scenario(cones=cones), faults=Faults(**faults))
    return backend(sc=sc, params=params)


# ------------------------------------------------------------------------ the file format
def test_faults_section_parses_checks_and_round_trips():
    s = parse_scenario("start: [0, 0, 0]\ngoal: [1, 0, 0]\nfaults:\n  detector_dropout: 0.2\n"
                       "  pose_late_s: 0.5\n", "s.yaml", check_map=False)
    assert s.faults.detector_dropout == 0.2 and s.faults.pose_late_s == 0.5 and s.faults.any
    again = parse_scenario(scenario_to_yaml(s), "again.yaml", check_map=False)
    assert again.faults == s.faults
    assert "faults" not in scenario_to_yaml(parse_scenario("start: [0, 0, 0]\ngoal: [1, 0, 0]\n",
                                                           "s.yaml", check_map=False))
    for bad, words in (("  detector_dropout: 1.5\n", "0..1"), ("  lidar_dropout: -0.1\n", ">= 0"),
                       ("  typo: 1\n", "unknown key"), ("  pose_outage_s: 0\n", "> 0"),
                       ("  depth_holes: .nan\n", "finite")):
        with pytest.raises(ScenarioError) as info:
            parse_scenario("start: [0, 0, 0]\ngoal: [1, 0, 0]\nfaults:\n" + bad, "s.yaml", check_map=False)
        assert "s.yaml:4: field 'faults." in info.value.one_line() and words in info.value.one_line()


def test_no_faults_draws_nothing():
    inj = FaultInjector(Faults(), np.random.default_rng(0))
    assert not inj.active
    state = inj.rng.bit_generator.state
    assert inj.pose(1.0, "est") == "est" and not inj.scan_lost(1.0) and not inj.reject_goal(1.0)
    assert inj.rng.bit_generator.state == state and inj.counts == {}


def test_outages_take_their_share_of_the_time():
    rng = np.random.default_rng(3)
    out = _Outages(0.2, 1.0)
    t = np.arange(0.0, 2000.0, 0.2)
    share = np.mean([out.active(float(x), rng) for x in t])
    assert share == pytest.approx(0.2, abs=0.04)


# ------------------------------------------------------------------------ navigation
def test_a_rejected_goal_fails_at_once_and_the_running_goal_goes_on():
    b = faulty(nav_goal_rejected=1.0)
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    assert b.goal_state(gid).status is GoalStatus.FAILED and not b.nav.busy
    events = b.drain_events()
    assert any(e["type"] == "fault" and e["fault"] == "nav_goal_rejected" for e in events)
    assert any(e["type"] == "goal_result" and "injected" in e["reason"] for e in events)


def test_an_accepted_goal_is_aborted_within_ten_seconds():
    b = faulty(nav_goal_aborted=1.0)
    gid = b.navigate_to(Pose2D(8.0, 3.0, 0.0))
    assert b.goal_state(gid).status in (GoalStatus.PENDING, GoalStatus.ACTIVE)
    assert run_until(b, lambda x: x.goal_state(gid).status.done, 10.5)
    assert b.goal_state(gid).status is GoalStatus.FAILED and b.time >= 2.0
    assert b.faults.counts == {"nav_goal_aborted": 1}


# ------------------------------------------------------------------------ services
def test_clear_costmap_times_out_and_relocalization_fails():
    b = faulty(clear_costmap_timeout=1.0, relocalization_fails=1.0)
    clear, reloc = b.clear_local_costmap(), b.request_relocalization()
    run_until(b, lambda x: False, 5.0)
    assert clear.status is CallStatus.PENDING
    assert reloc.status is CallStatus.FAILED and "injected" in reloc.error
    healthy = backend()
    call = healthy.clear_local_costmap()
    run_until(healthy, lambda x: call.done, 5.0)
    assert call.status is CallStatus.SUCCEEDED


# ------------------------------------------------------------------------ sensors
def test_lidar_outage_leaves_no_scan():
    b = faulty(lidar_dropout=1.0)
    run_until(b, lambda x: False, 2.0)
    assert b.scan_summary() is None and b.faults.counts["lidar_dropout"] >= 9


def test_late_and_missing_pose():
    late = faulty(pose_late_s=1.0)
    late.drive(0.2, 0.0)
    assert late.pose_estimate() is None  # nothing that old yet
    run_until(late, lambda x: False, 3.0)
    est = late.pose_estimate()
    assert est is not None and est.stamp <= late.time - 1.0 + 1e-6
    gone = faulty(pose_missing=1.0)
    gone.step()
    assert gone.pose_estimate() is None and gone.estimated_pose is None


# ------------------------------------------------------------------------ camera
CONES = ((3.0, 3.45, "red"), (3.0, 2.55, "yellow"))


def camera_params():
    return quiet_params(camera_enabled=True)


def observations(b, t_max=3.0):
    seen = []
    while b.time < t_max:
        b.step()
        seen += b.take_gate_observations()
    return seen


def test_detector_dropout_loses_every_frame():
    assert observations(faulty(params=camera_params(), cones=CONES))
    b = faulty(params=camera_params(), cones=CONES, detector_dropout=1.0)
    assert observations(b) == [] and b.faults.counts["detector_dropout"] > 10


def test_depth_holes_take_the_depth_of_cones_inside():
    b = faulty(params=camera_params(), cones=CONES, depth_holes=1.0)
    holed = 0
    while b.time < 3.0:
        b.step()
        holed += sum(1 for d in b.camera.last_detections if d.depth_m is not None and math.isnan(d.depth_m))
    assert holed > 0 and b.faults.counts["depth_holes"] > 10


def test_false_detections_add_phantom_cones_off_the_line_of_sight():
    b = faulty(params=camera_params(), false_detections=1.0)  # an empty room
    phantoms = 0
    while b.time < 2.0:
        b.step()
        phantoms += len(b.camera.last_detections)
    assert phantoms > 5 and b.faults.counts["false_detections"] > 5


def test_same_seed_same_faults():
    def run(seed):
        sc = dataclasses.replace(scenario(cones=CONES), faults=Faults(detector_dropout=0.5, lidar_dropout=0.3))
        b = backend(sc=sc, params=camera_params(), seed=seed)
        b.drive(0.1, 0.0)
        run_until(b, lambda x: False, 4.0)
        return b.faults.counts, b.true_pose
    assert run(4) == run(4)
