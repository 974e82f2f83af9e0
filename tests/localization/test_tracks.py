"""Gate tracks: association, confirmation, map rejection, passed marking, reversed gates,
target selection, planner constraints and kidnap handling."""
from __future__ import annotations

import math

import numpy as np
import pytest

from tests.localization.loc_helpers import StubGrid
from localization.tracks import GateTracker, TrackParams
from perception.observation import ConeSighting, GateObservation
from planning.geometry import Point2D, Pose2D
from planning.rules import Cone, Gate


def nearest_ahead(tracker: GateTracker, robot: Pose2D):
    """The first of ``targets_ahead`` (what the tree's fusion picks absent finished targets)."""
    ahead = tracker.targets_ahead(robot)
    return ahead[0] if ahead else None


def gate_obs(left, right, stamp, rng=None, noise=0.0, distance=3.0, reversed=False,
             left_colour="red", right_colour="yellow", virtual=None):
    """An observation of the gate with red cone ``left`` and yellow cone ``right`` (map frame)."""
    def jitter(p):
        if rng is None or noise == 0.0:
            return p
        return (p[0] + rng.normal(0, noise), p[1] + rng.normal(0, noise))

    lx, ly = jitter(left)
    rx, ry = jitter(right)
    g = Gate(Cone(lx, ly, left_colour), Cone(rx, ry, right_colour))
    mid = g.midpoint
    return GateObservation(stamp=stamp, target=Point2D(mid.x, mid.y), direction=g.direction,
                           left=ConeSighting(lx, ly, left_colour, virtual == "left"),
                           right=ConeSighting(rx, ry, right_colour, virtual == "right"),
                           distance=distance, reversed=reversed)


# a gate across the x axis at x = 2: red cone at (2, 0.5), yellow at (2, -0.5): direction +x
G1 = ((2.0, 0.5), (2.0, -0.5))
# a second gate further on at x = 5
G2 = ((5.0, 0.6), (5.0, -0.4))


def test_gate_direction_follows_the_cone_order():
    tracker = GateTracker()
    tracker.update([gate_obs(*G1, 0.0)])
    (tr,) = tracker.tracks
    assert tr.direction == pytest.approx(0.0, abs=1e-9)  # red on the left when heading +x
    swapped = GateTracker()
    # the same two cones but red at y = -0.5: the legal way through is -x
    swapped.update([gate_obs((2.0, -0.5), (2.0, 0.5), 0.0)])
    assert abs(swapped.tracks[0].direction) == pytest.approx(math.pi, abs=1e-9)


def test_association_merges_noisy_observations_and_separates_gates():
    rng = np.random.default_rng(1)
    tracker = GateTracker()
    obs = []
    for k in range(20):
        obs.append(gate_obs(*G1, 0.1 * k, rng, noise=0.1))
        obs.append(gate_obs(*G2, 0.1 * k + 0.05, rng, noise=0.1))
    tracker.update(obs)
    assert len(tracker.tracks) == 2
    t1 = min(tracker.tracks, key=lambda t: t.target.x)
    assert t1.n_obs == 20
    # the Kalman estimate is much better than one observation (noise 0.1 m)
    assert math.hypot(t1.left.x - 2.0, t1.left.y - 0.5) < 0.06
    assert math.hypot(t1.target.x - 2.0, t1.target.y) < 0.06
    assert t1.position_std() < 0.1


def test_observation_beyond_the_gating_distance_starts_a_new_track():
    tracker = GateTracker(TrackParams(gate_radius=0.6))
    tracker.update([gate_obs(*G1, 0.0)])
    tracker.update([gate_obs((2.0, 1.3), (2.0, 0.3), 0.1)])  # 0.8 m away
    assert len(tracker.tracks) == 2
    tracker.update([gate_obs((2.1, 0.6), (2.1, -0.4), 0.2)])  # 0.14 m from the first
    assert sorted(t.n_obs for t in tracker.tracks) == [1, 2]


def test_confirmation_after_n_observations_and_tentative_expiry():
    tracker = GateTracker(TrackParams(confirm_after=3, max_age_tentative=5.0))
    robot = Pose2D(0.0, 0.0, 0.0)
    tracker.update([gate_obs(*G1, 0.0)])
    tracker.update([gate_obs(*G1, 0.1)])
    assert not tracker.tracks[0].confirmed
    assert nearest_ahead(tracker, robot) is None
    tracker.update([gate_obs(*G1, 0.2)])
    assert tracker.tracks[0].confirmed
    assert nearest_ahead(tracker, robot) is tracker.tracks[0]
    tracker.update([gate_obs(*G2, 1.0)], now=1.0)
    tracker.prune(7.0)  # G2 is tentative and 6 s old; G1 is confirmed and stays
    assert len(tracker.tracks) == 1 and tracker.tracks[0].confirmed
    events = [e["event"] for e in tracker.drain_events()]
    assert events.count("created") == 2 and "confirmed" in events and "dropped" in events
    assert tracker.drain_events() == []


def _corridor_grid():
    # 10 m x 4 m at 0.1 m: walls along y = -1.5 and y = 1.5, unknown beyond x = 8
    occ = np.zeros((40, 100), dtype=bool)
    unknown = np.zeros((40, 100), dtype=bool)
    occ[4, :] = True
    occ[35, :] = True
    unknown[:, 80:] = True
    unknown[:4, :] = unknown[36:, :] = True
    return StubGrid(occ, 0.1, (-1.0, -2.0), unknown=unknown)


def test_tracks_outside_the_map_in_walls_or_unknown_space_are_rejected():
    grid = _corridor_grid()
    tracker = GateTracker(TrackParams(confirm_after=1), grid=grid)
    tracker.update([
        gate_obs(*G1, 0.0),                                   # fine
        gate_obs((4.0, -1.1), (4.0, -1.55), 0.1, distance=2.0),  # right cone in the wall
        gate_obs((8.5, 0.5), (8.5, -0.5), 0.2),               # unknown space
        gate_obs((20.0, 0.5), (20.0, -0.5), 0.3),             # outside the map
    ])
    legal = {t.id: t.legal for t in tracker.tracks}
    reasons = sorted(t.reject_reason for t in tracker.tracks if not t.legal)
    assert sum(legal.values()) == 1
    assert any("wall" in r for r in reasons)
    assert any("unknown" in r for r in reasons)
    assert any("outside" in r for r in reasons)
    ahead = tracker.targets_ahead(Pose2D(0.0, 0.0, 0.0))
    assert [t.target.x for t in ahead] == [pytest.approx(2.0)]
    cons = tracker.planning_constraints()
    assert len(cons.gates) == 1 and len(cons.cones) == 2
    # more sightings of the rejected gate are absorbed, not turned into new tracks
    tracker.update([gate_obs((8.5, 0.5), (8.5, -0.5), 0.4)])
    assert len(tracker.tracks) == 4


def _drive(tracker, poses, t0=0.0, dt=0.1):
    passed = []
    for k, p in enumerate(poses):
        passed += tracker.observe_robot(t0 + k * dt, p)
    return passed


def test_driving_through_a_gate_marks_it_passed_and_it_stays_passed():
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.update([gate_obs(*G1, 0.0), gate_obs(*G2, 0.0)])
    robot = Pose2D(0.0, 0.0, 0.0)
    assert nearest_ahead(tracker, robot).target.x == pytest.approx(2.0)
    poses = [Pose2D(0.1 * k, 0.05, 0.0) for k in range(0, 31)]  # x from 0 to 3 m
    passed = _drive(tracker, poses)
    assert [t.target.x for t in passed] == [pytest.approx(2.0)]
    assert passed[0].passed_through
    # next target: the second gate, not the one behind
    assert nearest_ahead(tracker, poses[-1]).target.x == pytest.approx(5.0)
    # seeing the passed gate again (from its exit side: reversed) keeps it passed
    tracker.update([gate_obs(*G1, 5.0, reversed=True)])
    g1 = min(tracker.tracks, key=lambda t: t.target.x)
    assert g1.passed and g1.n_obs == 2 and g1.seen_reversed == 1
    # turning around towards the passed gate: it is still not a target, G2 is
    assert [t.target.x for t in tracker.targets_ahead(Pose2D(3.0, 0.0, math.pi))] == [pytest.approx(5.0)]
    cons = tracker.planning_constraints()
    assert len(cons.gates) == 2 and len(cons.passed_gates) == 1


def test_a_reversed_gate_is_a_one_way_door():
    tracker = GateTracker(TrackParams(confirm_after=1))
    # robot at x = 4 looking back at G1 (it stands on G1's exit side): the camera sees it reversed
    tracker.update([gate_obs(*G1, 0.0, reversed=True)])
    (tr,) = tracker.tracks
    robot = Pose2D(4.0, 0.0, math.pi)
    assert tr.direction == pytest.approx(0.0, abs=1e-9)  # the legal direction is still +x
    assert tr.reversed_for(robot)
    assert nearest_ahead(tracker, robot) is None
    # driving through it against its direction does not mark it passed
    assert _drive(tracker, [Pose2D(4.0 - 0.1 * k, 0.0, math.pi) for k in range(40)]) == []
    assert not tr.passed
    # the planner still gets the gate with its direction (closed from the exit side)
    (g,) = tracker.planning_constraints().gates
    assert g.direction == pytest.approx(0.0, abs=1e-9)
    # from the entry side it is a legal target
    assert nearest_ahead(tracker, Pose2D(0.0, 0.0, 0.0)) is tr


def test_going_around_a_gate_outside_marks_it_passed_but_not_through():
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.update([gate_obs(*G1, 0.0)])
    passed = _drive(tracker, [Pose2D(0.1 * k, 1.4, 0.0) for k in range(31)])
    assert len(passed) == 1 and passed[0].passed_through is False


def test_pose_jumps_do_not_pass_gates():
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.update([gate_obs(*G1, 0.0)])
    assert _drive(tracker, [Pose2D(0.0, 0.0, 0.0), Pose2D(4.0, 0.0, 0.0)]) == []  # kidnap-sized jump
    assert not tracker.tracks[0].passed


def test_single_cone_track_passed_when_behind_and_upgraded_to_gate():
    tracker = GateTracker(TrackParams(confirm_after=1))
    # a red cone alone at (2, 0.5); the virtual partner 0.9 m to its right
    single = gate_obs((2.0, 0.5), (2.0, -0.4), 0.0, virtual="right")
    tracker.update([single])
    (tr,) = tracker.tracks
    assert tr.kind == "single" and tr.right is None
    assert [c.colour for c in tracker.planning_constraints().cones] == ["red"]
    assert tracker.planning_constraints().gates == []
    # later the yellow partner is seen: the same track becomes a gate
    tracker.update([gate_obs((2.05, 0.5), (2.0, -0.5), 1.0)])
    assert len(tracker.tracks) == 1 and tr.kind == "gate" and tr.right is not None
    assert len(tracker.planning_constraints().gates) == 1

    lone = GateTracker(TrackParams(confirm_after=1))
    lone.update([gate_obs((2.0, 0.5), (2.0, -0.4), 0.0, virtual="right")])
    passed = _drive(lone, [Pose2D(0.1 * k, -0.2, 0.0) for k in range(31)])
    assert len(passed) == 1


def test_bad_observations_are_counted_not_raised():
    tracker = GateTracker()
    bad = gate_obs(*G1, 0.0)
    nan = GateObservation(stamp=float("nan"), target=bad.target, direction=bad.direction,
                          left=bad.left, right=bad.right, distance=1.0)
    both_virtual = GateObservation(stamp=0.0, target=bad.target, direction=0.0,
                                   left=ConeSighting(2, 0.5, "red", True), right=ConeSighting(2, -0.5, "yellow", True),
                                   distance=1.0)
    tracker.update([nan, both_virtual, object()])
    assert tracker.tracks == [] and tracker.rejected_observations == 3


def test_clear_and_forget_since_after_a_silent_kidnap():
    tracker = GateTracker(TrackParams(confirm_after=2))
    tracker.update([gate_obs(*G1, 1.0), gate_obs(*G1, 1.5)])
    # from t = 10 the pose was wrong: a phantom gate and a corrupted sighting of G1
    tracker.update([gate_obs((3.0, 3.5), (3.0, 2.5), 10.0), gate_obs((3.0, 3.5), (3.0, 2.5), 10.5)])
    assert len(tracker.tracks) == 2
    tracker.forget_since(10.0)
    assert len(tracker.tracks) == 1 and tracker.tracks[0].n_obs == 2 and tracker.tracks[0].confirmed
    tracker.clear()
    assert tracker.tracks == [] and nearest_ahead(tracker, Pose2D(0, 0, 0)) is None


def test_reanchor_moves_recent_observations_onto_the_old_track():
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.update([gate_obs(*G1, 1.0)])
    # after a silent kidnap the estimate was off by (+1, +2): G1 was placed at (3, 2.5)/(3, 1.5)
    tracker.update([gate_obs((3.0, 2.5), (3.0, 1.5), 10.0)])
    assert len(tracker.tracks) == 2
    tracker.reanchor(Pose2D(-1.0, -2.0, 0.0), since=10.0)
    assert len(tracker.tracks) == 1
    assert tracker.tracks[0].n_obs == 2
    assert tracker.tracks[0].target.x == pytest.approx(2.0, abs=1e-6)


def test_passed_mark_survives_a_rebuild():
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.update([gate_obs(*G1, 0.0)])
    _drive(tracker, [Pose2D(0.1 * k, 0.0, 0.0) for k in range(31)])
    assert tracker.tracks[0].passed
    tracker.reanchor(Pose2D(0.0, 0.0, 0.0), since=100.0)
    assert tracker.tracks[0].passed
    tracker.forget_since(1.0)  # passed at t = 2.0 (after 1.0): judged with a doubtful pose
    assert not tracker.tracks[0].passed


def test_single_cone_target_is_clamped_into_free_space():
    grid = _corridor_grid()  # wall cells along y = -1.55 (row 4) and y = 1.55 (row 35)
    tracker = GateTracker(TrackParams(confirm_after=1), grid=grid)
    # a red (keep-left) cone near the south wall: its virtual partner lies to its right
    # (south) beyond the wall, and the midpoint inside the wall
    obs = gate_obs((3.0, -0.8), (3.0, -2.4), 0.0, virtual="right")
    assert obs.target.y == pytest.approx(-1.6)  # midpoint inside the wall band
    tracker.update([obs])
    (tr,) = tracker.tracks
    assert tr.legal, tr.reject_reason
    t = tr.target
    assert grid.is_free_world(t.x, t.y)
    # the middle of the 0.7 m gap: 0.35 m from the cone (contact 0.25 + margin 0.1), 0.35 m
    # from the first wall cell at y = -1.5 (clearance 0.2 + margin 0.1 at least)
    assert -1.2 <= t.y <= -1.1 and t.x == pytest.approx(3.0)
    # numpy scalars in observations are fine
    tracker.update([gate_obs((np.float32(3.0), np.float32(-0.8)), (3.0, -2.4), 0.1, virtual="right")])
    assert tr.n_obs == 2


def test_single_cone_aim_is_in_its_legal_gap_never_at_a_wall():
    grid = _corridor_grid()  # walls at y = -1.55 and y = 1.55 (0.1 m cells), free between
    tracker = GateTracker(TrackParams(confirm_after=1), grid=grid)
    # a red cone on the centre line, seen going +x: its virtual partner 0.9 m to its right
    tracker.update([gate_obs((3.0, 0.0), (3.0, -0.9), 0.0, virtual="right")])
    (tr,) = tracker.tracks
    aim = tr.target
    assert aim.x == pytest.approx(3.0) and -0.75 <= aim.y <= -0.25   # right of the cone (legal side)
    assert tr.aimable and tracker.targets_ahead(Pose2D(0.0, 0.0, 0.0)) == [tr]
    # the partner's midpoint beyond the middle of the gap is pulled back to at most the middle
    deep = GateTracker(TrackParams(confirm_after=1), grid=grid)
    deep.update([gate_obs((3.0, 0.0), (3.0, -2.8), 0.0, virtual="right")])
    wall_gap = 1.5 - 0.0   # first non-free cell south of the cone starts at y = -1.5
    assert -0.5 * wall_gap - 0.03 <= deep.tracks[0].target.y < -0.25
    assert deep.tracks[0].target.y + 1.5 >= TrackParams().target_clearance


def test_single_cone_without_room_on_its_side_is_a_constraint_not_a_target():
    grid = _corridor_grid()
    tracker = GateTracker(TrackParams(confirm_after=1), grid=grid)
    # a red cone 0.3 m off the south wall: no point 0.25 m from it and 0.2 m from the wall
    tracker.update([gate_obs((3.0, -1.2), (3.0, -2.1), 0.0, virtual="right")])
    (tr,) = tracker.tracks
    assert tr.legal and not tr.aimable
    assert tracker.targets_ahead(Pose2D(0.0, 0.0, 0.0)) == []
    assert [c.colour for c in tracker.planning_constraints().cones] == ["red"]


def test_single_cone_whose_gap_leaves_no_margin_is_not_a_target():
    """A 0.58 m gap from a cone to the wall (a gate's blue cone seen alone, seed 2 run 92 of
    the bench) fits the robot's 0.34 m disc with 8 cm to spare: not driven through."""
    grid = _corridor_grid()  # first wall cell south of the cone at y = -1.5
    tight = GateTracker(TrackParams(confirm_after=1), grid=grid)
    tight.update([gate_obs((3.0, -0.92), (3.0, -2.4), 0.0, virtual="right")])
    assert tight.tracks[0].legal and not tight.tracks[0].aimable
    roomy = GateTracker(TrackParams(confirm_after=1), grid=grid)
    roomy.update([gate_obs((3.0, -0.8), (3.0, -2.4), 0.0, virtual="right")])
    assert roomy.tracks[0].aimable


def _single(cone, colour, stamp, partner_offset=-0.9):
    """A single-cone sighting of ``cone`` (red/orange: left; else right), virtual partner across y."""
    x, y = cone
    if colour in ("red", "orange"):
        return gate_obs((x, y), (x, y + partner_offset), stamp, left_colour=colour, virtual="right")
    return gate_obs((x, y - partner_offset), (x, y), stamp, right_colour=colour, virtual="left")


def test_a_gate_seen_one_cone_at_a_time_becomes_one_gate_track():
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.observe_robot(0.0, Pose2D(-1.0, 0.0, 0.0))  # looking along +x at the gate at x = 2
    tracker.update([_single((2.0, 0.8), "red", 0.0)])
    (first,) = tracker.tracks
    tracker.update([_single((2.0, -0.8), "yellow", 1.0, partner_offset=0.9)])
    (tr,) = tracker.tracks
    assert tr is first and tr.kind == "gate" and tr.left_colour == "red" and tr.right_colour == "yellow"
    assert tr.target.x == pytest.approx(2.0) and tr.target.y == pytest.approx(0.0)
    assert tr.direction == pytest.approx(0.0)  # red on the left going +x
    assert tr.n_obs == 2 and [len(tr.history)] == [2]
    merged = [e for e in tracker.drain_events() if e["event"] == "became_gate"]
    assert merged and merged[-1]["merged"] == 2
    assert len(tracker.planning_constraints().gates) == 1
    # seen from its exit side it is a one-way door, never a target
    assert tr.reversed_for(Pose2D(3.0, 0.0, math.pi)) and nearest_ahead(tracker, Pose2D(3.0, 0.0, math.pi)) is None


def test_a_single_passed_before_its_partner_is_seen_makes_a_passed_gate():
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.update([_single((2.0, 0.8), "red", 0.0)])
    _drive(tracker, [Pose2D(0.1 * k, 0.0, 0.0) for k in range(31)])  # drives by the red cone
    assert tracker.tracks[0].passed
    tracker.update([_single((2.0, -0.8), "yellow", 5.0, partner_offset=0.9)])
    (tr,) = tracker.tracks
    assert tr.kind == "gate" and tr.passed
    assert tracker.planning_constraints().passed_gates == tracker.planning_constraints().gates


@pytest.mark.parametrize("second, colour", [
    ((2.0, -0.8), "red"),        # the same side: two single cones, no gate
    ((2.0, -2.0), "yellow"),     # 2.8 m apart: wider than any gate
    ((2.3, 0.8), "yellow"),      # 0.3 m apart: narrower than any gate
])
def test_singles_that_make_no_gate_stay_singles(second, colour):
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.update([_single((2.0, 0.8), "red", 0.0)])
    offset = -0.9 if colour in ("red", "orange") else 0.9
    tracker.update([_single(second, colour, 1.0, partner_offset=offset)])
    assert [t.kind for t in tracker.tracks] == ["single", "single"]


def test_singles_along_the_robots_way_are_no_gate():
    """Two cones of opposite sides one behind the other as the robot looks (a slalom's pair):
    their segment runs along the line of sight, so they are not one gate (as in perception)."""
    tracker = GateTracker(TrackParams(confirm_after=1))
    tracker.observe_robot(0.0, Pose2D(-1.0, 0.0, 0.0))
    tracker.update([_single((2.0, 0.1), "red", 0.0)])
    tracker.update([_single((4.0, -0.1), "yellow", 1.0, partner_offset=0.9)])
    assert [t.kind for t in tracker.tracks] == ["single", "single"]


def test_with_a_map_only_cones_across_the_corridor_pair_into_a_gate():
    # a slalom's red and yellow, 2.1 m apart along the corridor, the robot beside them (so its
    # line of sight alone would call them a gate): the map says they do not span the way
    robot = Pose2D(3.0, -1.2, math.pi / 2)
    for grid, kinds in ((None, ["gate"]), (_corridor_grid(), ["single", "single"])):
        tracker = GateTracker(TrackParams(confirm_after=1), grid=grid)
        tracker.observe_robot(0.0, robot)
        tracker.update([_single((2.0, 0.3), "red", 0.0)])
        tracker.update([_single((4.0, -0.3), "yellow", 1.0, partner_offset=0.9)])
        assert [t.kind for t in tracker.tracks] == kinds
    # across the corridor they do
    tracker = GateTracker(TrackParams(confirm_after=1), grid=_corridor_grid())
    tracker.observe_robot(0.0, Pose2D(0.0, 0.0, 0.0))
    tracker.update([_single((2.0, 0.8), "red", 0.0)])
    tracker.update([_single((2.0, -0.8), "yellow", 1.0, partner_offset=0.9)])
    assert [t.kind for t in tracker.tracks] == ["gate"]


def test_a_tentative_single_pairs_only_once_confirmed():
    """A false detection makes a tentative track: it never pairs a real cone into a gate."""
    tracker = GateTracker(TrackParams(confirm_after=3))
    tracker.observe_robot(0.0, Pose2D(-1.0, 0.0, 0.0))
    tracker.update([_single((2.0, 0.8), "red", s) for s in (0.0, 0.2, 0.4)])
    tracker.update([_single((2.0, -0.8), "yellow", 0.6, partner_offset=0.9)])  # once: maybe a phantom
    assert [t.kind for t in tracker.tracks] == ["single", "single"]
    tracker.update([_single((2.0, -0.8), "yellow", s, partner_offset=0.9) for s in (0.8, 1.0)])
    assert [t.kind for t in tracker.tracks] == ["gate"]
