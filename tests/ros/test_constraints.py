"""Planning constraints -> Nav2 obstacle points (mission/ros/constraints.py; no ROS needed)."""
from __future__ import annotations

import math

import numpy as np

from behaviours.robot import PlanningConstraints
from mission.ros.constraints import (ConstraintParams, DoorState, GridView, constraint_points,
                                     cone_points, flank_end)
from planning.rules import Cone, make_gate

GATE = make_gate(Cone(0.0, 0.5, "red"), Cone(0.0, -0.5, "yellow"))  # legal direction +x


def _near(pts, x, y, tol=1e-6):
    return bool((np.hypot(pts[:, 0] - x, pts[:, 1] - y) < tol).any())


def test_cone_ring_has_radius_and_spacing():
    pts = cone_points(1.0, 2.0, 0.075, 0.05)
    assert _near(pts, 1.0, 2.0)
    ring = np.hypot(pts[1:, 0] - 1.0, pts[1:, 1] - 2.0)
    assert np.allclose(ring, 0.075)
    gaps = np.hypot(*np.diff(pts[1:], axis=0).T)
    assert gaps.max() <= 0.05 + 1e-9


def test_door_opens_and_closes_with_hysteresis():
    c = PlanningConstraints(gates=[GATE])
    params = ConstraintParams(flank_max_m=0.5)
    doors = DoorState(0.4)

    def across(robot):
        pts = constraint_points(c, robot, None, params, doors)
        return bool(((np.abs(pts[:, 0]) < 1e-9) & (np.abs(pts[:, 1]) < 0.3)).any())

    assert not across((-1.0, 0.0))   # entry side: open
    assert not across((0.2, 0.0))    # passing through: never closes on the robot
    assert across((0.6, 0.0))        # beyond the margin: a closed one-way door
    assert across((0.0, 0.0))        # stays closed on the line (hysteresis)
    assert not across((-0.6, 0.0))   # far enough back on the entry side: open again


def test_flanks_reach_the_nearest_wall_or_the_maximum():
    occ = np.zeros((40, 40), bool)
    occ[30:, :] = True                # a wall from y = 1.0 m up (origin -2, 0.1 m cells)
    grid = GridView(occ, (-2.0, -2.0), 0.1)
    assert abs(flank_end(0.0, 0.5, 0.0, 1.0, grid, 3.0, 0.05)[1] - 1.0) < 0.051
    pts = constraint_points(PlanningConstraints(gates=[GATE]), None, grid, ConstraintParams(flank_max_m=3.0))
    assert pts[:, 1].max() <= 1.05                 # left flank stops at the wall
    assert abs(pts[:, 1].min() - (-2.0)) < 0.06    # right flank: off the grid counts as wall (y = -2)
    free = constraint_points(PlanningConstraints(gates=[GATE]), None, None, ConstraintParams(flank_max_m=3.0))
    assert math.isclose(free[:, 1].max(), 3.5, abs_tol=1e-6) and math.isclose(free[:, 1].min(), -3.5, abs_tol=1e-6)


def test_grid_from_occupancy_data():
    data = [0, 100, -1, 0, 0, 0]     # 3 x 2, row 0 = bottom
    g = GridView.from_data(data, 3, 2, 0.5, (0.0, 0.0))
    assert g.occupied_world(0.75, 0.25) and not g.occupied_world(0.25, 0.25)
    assert not g.occupied_world(1.25, 0.25)          # unknown is not a wall by default
    assert GridView.from_data(data, 3, 2, 0.5, (0.0, 0.0), unknown_is_occupied=True).occupied_world(1.25, 0.25)
    assert g.occupied_world(-0.1, 0.25)              # outside = wall


def test_no_constraints_no_points():
    assert constraint_points(PlanningConstraints(), (0.0, 0.0)).shape == (0, 2)


def test_loopback_profile_file_matches_the_embedded_copy():
    from pathlib import Path
    import xml.dom.minidom

    from mission.ros.env import PROFILE_XML, localhost_environ

    path = Path(__file__).resolve().parents[2] / "ros" / "fastdds_localhost.xml"
    assert path.read_text() == PROFILE_XML
    xml.dom.minidom.parseString(PROFILE_XML)  # well-formed
    assert "<address>127.0.0.1</address>" in PROFILE_XML and "Multicast" not in PROFILE_XML
    env = localhost_environ(5, base={})
    assert env["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST" and env["ROS_DOMAIN_ID"] == "5"
    assert env["FASTRTPS_DEFAULT_PROFILES_FILE"] == env["FASTDDS_DEFAULT_PROFILES_FILE"] == str(path)
