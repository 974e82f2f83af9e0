"""The judge (SPEC section 1) on hand-made trajectories: sides, gates, rotation, range, contact."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mission.judge import judge_run, pair_gates
from mission.scenario import Obstacle, Scenario
from planning.geometry import Pose2D
from planning.rules import Cone

EAST = [(0.0, 0.0), (8.0, 0.0)]
WEST = [(8.0, 0.0), (0.0, 0.0)]


def scen(*cones, obstacles=()):
    return Scenario(start=Pose2D(0, 0), goal=Pose2D(8, 0), cones=list(cones), obstacles=list(obstacles))


def kinds(verdict, kind):
    return [e for e in verdict.events if e["type"] == kind]


@pytest.mark.parametrize("colour,y,side,legal", [
    ("red", 0.5, "left", True), ("red", -0.5, "right", False),
    ("orange", 0.5, "left", True), ("orange", -0.5, "right", False),
    ("yellow", -0.5, "right", True), ("yellow", 0.5, "left", False),
    ("blue", -0.5, "right", True), ("blue", 0.5, "left", False),
    ("green", 0.5, "left", True), ("green", -0.5, "right", True),
])
def test_each_side_of_each_colour(line, colour, y, side, legal):
    v = judge_run(line(EAST), scen(Cone(4.0, y, colour)), None)
    (p,) = kinds(v, "cone_pass")
    assert p["side"] == side and p["legal"] is legal and p["colour"] == colour
    assert p["t"] == pytest.approx(4.0 / 0.25, abs=0.06) and p["x"] == pytest.approx(4.0, abs=0.02)
    assert v.cone_violations == (0 if legal else 1) and v.passes == 1


def test_side_follows_motion_not_yaw(line):
    # driving east backwards (yaw west): the red cone north of the path is on the LEFT of the motion
    v = judge_run(line(EAST, backwards=True), scen(Cone(4.0, 0.5, "red")), None)
    assert [p["side"] for p in kinds(v, "cone_pass")] == ["left"] and v.cone_violations == 0
    # and going west the same cone is on the right
    v = judge_run(line(WEST), scen(Cone(4.0, 0.5, "red")), None)
    assert [p["side"] for p in kinds(v, "cone_pass")] == ["right"] and v.cone_violations == 1


def test_gate_passed_legally(line):
    s = scen(Cone(4.0, 0.5, "red"), Cone(4.0, -0.5, "yellow"))
    v = judge_run(line(EAST), s, None)
    assert (v.gates_passed, v.gates_reversed, v.cone_violations, v.passes) == (1, 0, 0, 2)
    (g,) = kinds(v, "gate_passed")
    assert g["cones"] == [0, 1] and g["x"] == pytest.approx(4.0, abs=1e-6)


def test_gate_crossed_reversed_breaks_both_rules(line):
    s = scen(Cone(4.0, 0.5, "red"), Cone(4.0, -0.5, "yellow"))
    v = judge_run(line(WEST), s, None)
    assert (v.gates_passed, v.gates_reversed, v.cone_violations) == (0, 1, 2)


def test_around_the_gate_outside_breaks_one_rule(line):
    s = scen(Cone(4.0, 0.5, "red"), Cone(4.0, -0.5, "yellow"))
    v = judge_run(line([(0.0, 1.3), (8.0, 1.3)]), s, None)  # north of the red cone
    assert (v.gates_passed, v.cone_violations) == (0, 1)
    (bad,) = kinds(v, "violation")
    assert bad["colour"] == "red" and bad["side"] == "right"
    v = judge_run(line([(0.0, -1.3), (8.0, -1.3)]), s, None)  # south of the yellow cone
    assert (v.gates_passed, v.cone_violations) == (0, 1) and kinds(v, "violation")[0]["colour"] == "yellow"


def test_pure_rotation_passes_nothing():
    n = 400
    t = np.arange(n) * 0.05
    spin = np.c_[t, np.full(n, 2.0), np.zeros(n), np.linspace(0, 4 * math.pi, n)]  # two turns in place
    v = judge_run(spin, scen(Cone(2.4, 0.0, "red"), Cone(1.6, 0.3, "yellow")), None)
    assert v.passes == 0 and v.cone_violations == 0


def test_turning_back_is_no_pass(line):
    # drive north towards a cone, turn in place, drive back: the cone never went behind
    out = line([(0.0, 0.0), (0.0, 1.0)])
    spin = np.c_[out[-1, 0] + 0.05 * np.arange(1, 60), np.zeros(59), np.ones(59), np.linspace(math.pi / 2, 3 * math.pi / 2, 59)]
    back = line([(0.0, 1.0), (0.0, 0.0)], t0=spin[-1, 0] + 0.05)
    v = judge_run(np.vstack([out, spin, back]), scen(Cone(0.4, 1.6, "yellow")), None)
    assert v.passes == 0


def test_pass_range_is_1_5_m(line):
    v = judge_run(line(EAST), scen(Cone(4.0, 1.45, "yellow"), Cone(6.0, -1.55, "red")), None)
    assert [(p["cone"], p["legal"]) for p in kinds(v, "cone_pass")] == [(0, False)]


def test_arc_passes_each_cone_once_on_its_side():
    # a left turn of radius 1.0 m through 180 degrees; a cone inside the arc is passed on the
    # left, one outside on the right, each exactly once
    th = np.linspace(-math.pi / 2, math.pi / 2, 500)
    traj = np.c_[np.arange(500) * 0.05, np.cos(th), 1.0 + np.sin(th), th + math.pi / 2]
    v = judge_run(traj, scen(Cone(0.5, 1.0, "red"), Cone(1.8, 1.2, "yellow")), None)
    sides = {p["cone"]: p["side"] for p in kinds(v, "cone_pass")}
    assert sides == {0: "left", 1: "right"} and v.passes == 2 and v.cone_violations == 0


def test_passing_twice_counts_twice(line):
    # east north of the cone, back west south of it: the cone is on the right both times
    v = judge_run(line([(0, 0), (8, 0), (8, -1), (0, -1)]), scen(Cone(4.0, -0.5, "red")), None)
    assert [p["side"] for p in kinds(v, "cone_pass")] == ["right", "right"] and v.cone_violations == 2
    # east, then back west on the same side: right, then left
    v = judge_run(line([(0, 0), (8, 0), (8, 0.2), (0, 0.2)]), scen(Cone(4.0, -0.5, "yellow")), None)
    assert [p["side"] for p in kinds(v, "cone_pass")] == ["right", "left"] and v.cone_violations == 1


def test_pairing_uses_make_gate_narrowest_first():
    cones = [Cone(0, 0.5, "red"), Cone(0, -0.5, "yellow"), Cone(0, -1.4, "blue"), Cone(5, 0, "green"),
             Cone(9, 0.2, "red"), Cone(9, 3.0, "yellow")]  # 2.8 m apart: no gate
    gates = pair_gates(cones)
    assert [(li, ri) for li, ri, _ in gates] == [(0, 1)]
    assert gates[0][2].direction == pytest.approx(0.0)


# --------------------------------------------------------------------------- contact
def test_wall_contact_is_the_disc_touching_a_wall_cell(line, room):
    # the room's north wall occupies y >= 2.85 (cells of 0.05 m); the disc has r = 0.17
    near = judge_run(line([(0.0, 2.85 - 0.16), (3.0, 2.85 - 0.16)]), scen(), room)
    clear = judge_run(line([(0.0, 2.85 - 0.18), (3.0, 2.85 - 0.18)]), scen(), room)
    assert near.collisions == 1 and kinds(near, "contact")[0]["with"] == ["wall"]
    assert clear.collisions == 0


def test_contact_episodes_and_what_was_touched(line, room):
    s = scen(Cone(2.0, 0.0, "red"), obstacles=[Obstacle(box=(4.0, -0.3, 4.4, 0.3)),
                                               Obstacle(circle=(6.5, 0.2, 0.1))])
    v = judge_run(line([(0.0, 0.0), (8.0, 0.0)]), s, room)
    assert v.collisions == 3
    assert [c["with"] for c in kinds(v, "contact")] == [["cone 0"], ["obstacle 0"], ["obstacle 1"]]
    starts = [c["t"] for c in kinds(v, "contact")]
    assert starts[0] == pytest.approx((2.0 - 0.17 - 0.075) / 0.25, abs=0.06)
    # a pass-by with 5 cm to spare touches nothing
    s2 = scen(Cone(2.0, 0.17 + 0.075 + 0.05, "red"))
    assert judge_run(line(EAST), s2, room).collisions == 0


def test_moving_obstacle_contact_uses_its_track_in_time(line):
    traj = line(EAST)  # the robot is at x = 4 at t = 16 s
    t = traj[:, 0]

    def track(t_cross):
        # an obstacle (r 0.2) crossing the path at x = 4 from south to north, at y = 0 when t = t_cross
        y = (t - t_cross) * 0.5
        return np.c_[t, np.full(len(t), 7), np.full(len(t), 4.0), y, np.full(len(t), 0.2)]

    s = scen()
    hit = judge_run(traj, s, None, track(16.0))
    miss = judge_run(traj, s, None, track(40.0))
    assert hit.collisions == 1 and kinds(hit, "contact")[0]["with"] == ["moving 7"]
    assert miss.collisions == 0
    # without a track the judge moves the scenario's obstacles itself
    mover = Obstacle(circle=(4.0, -8.0, 0.2), path=((4.0, 8.0),), speed=0.5)  # at y = 0 at t = 16 s
    assert judge_run(traj, scen(obstacles=[mover]), None, None).collisions == 1
    assert judge_run(traj, scen(obstacles=[mover]), None, np.zeros((0, 5))).collisions == 0


def test_a_kidnap_teleport_passes_nothing(line):
    # driven east to x = 2, then set down at x = 6 (past the gate) and driven on: the teleport
    # across the gate is no motion, so nothing is passed or crossed
    a = line([(0.0, 0.0), (2.0, 0.0)])
    b = line([(6.0, 0.3), (8.0, 0.3)], t0=a[-1, 0] + 3.0)
    s = scen(Cone(4.0, 0.5, "yellow"), Cone(4.0, -0.5, "red"))  # a reversed gate on the way
    v = judge_run(np.vstack([a, b]), s, None)
    assert (v.passes, v.cone_violations, v.gates_passed, v.gates_reversed) == (0, 0, 0, 0)
    # the same path driven is a reversed crossing
    v = judge_run(line([(0.0, 0.0), (8.0, 0.0)]), s, None)
    assert (v.gates_reversed, v.cone_violations) == (1, 2)


def test_a_small_circle_passes_nothing_but_a_wide_turn_does():
    # the relocalize manoeuvre: two circles of radius 0.2 m at 0.2 m/s; cones 0.8-1.4 m away
    th = np.linspace(0.0, 4 * math.pi, 1300)
    circle = np.c_[np.arange(len(th)) * 0.05, 0.2 * np.sin(th), 0.2 - 0.2 * np.cos(th), th]
    cones = [Cone(0.0, -0.8, "red"), Cone(1.2, 0.5, "yellow"), Cone(-0.9, 0.9, "blue"), Cone(0.0, 1.4, "red")]
    v = judge_run(circle, scen(*cones), None)
    assert v.passes == 0 and v.cone_violations == 0
    # a 1.5 m radius turn with a cone 0.6 m outside it is a pass (on the outside: right)
    th = np.linspace(-math.pi / 2, 0.0, 400)
    arc = np.c_[np.arange(len(th)) * 0.05, 1.5 * np.cos(th), 1.5 + 1.5 * np.sin(th), th + math.pi / 2]
    v = judge_run(arc, scen(Cone(2.1 * math.cos(-math.pi / 4), 1.5 + 2.1 * math.sin(-math.pi / 4), "yellow")), None)
    assert [p["side"] for p in kinds(v, "cone_pass")] == ["right"] and v.cone_violations == 0
