"""Camera coverage and the peek for a single cone's hidden partner: what counts as seen, when the
peek fires, that it only turns, ends, is preempted cleanly and is bounded by the clock."""
from __future__ import annotations

import math

import numpy as np
import pytest
from py_trees.common import Status

from behaviours import blackboard
from behaviours.blackboard import Target
from behaviours.config import PeekConfig
from behaviours.coverage import Camera, CameraCoverage, partner_cells
from behaviours.gather import GatherCameraCoverage
from behaviours.peek import PeekForPartner
from behaviours.robot import PoseEstimate
from behaviours.timeout import ClockTimeout
from planning.geometry import Point2D, Pose2D
from planning.maps import OccupancyGrid
from tests.scripted_robot import ScriptedRobot
from tests.support import config, context, set_bb

RES = 0.05
CAMERA = Camera(math.radians(31.8), 5.0, 33)


def grid_with(*boxes: tuple[float, float, float, float], size: float = 10.0) -> OccupancyGrid:
    """A size x size m map (origin 0, 0), walls round the edge and the given boxes (x0, y0, x1, y1)."""
    n = int(round(size / RES))
    occ = np.zeros((n, n), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    for x0, y0, x1, y1 in boxes:
        occ[int(y0 / RES):int(math.ceil(y1 / RES)), int(x0 / RES):int(math.ceil(x1 / RES))] = True
    return OccupancyGrid.from_occupied(occ, RES)


def covered_at(cov: CameraCoverage, x: float, y: float) -> bool:
    ix, iy = int(x / cov.resolution), int(y / cov.resolution)
    return bool(cov.covered(np.array([iy]), np.array([ix]))[0])


def test_coverage_marks_the_field_of_view_in_line_of_sight_after_a_few_ticks():
    grid = grid_with((3.0, 4.5, 3.2, 5.5))  # a short wall 2 m ahead of the robot
    cov = CameraCoverage(grid, 0.1, ticks_needed=3)
    pose = Pose2D(1.0, 5.0, 0.0)
    for _ in range(2):
        cov.mark(pose, CAMERA)
    assert not covered_at(cov, 2.5, 5.0), "two ticks in view are not enough"
    cov.mark(pose, CAMERA)
    assert covered_at(cov, 2.5, 5.0)  # ahead, before the wall
    assert covered_at(cov, 4.0, 6.2)  # 22 deg left, past the wall's end
    assert not covered_at(cov, 4.0, 5.0), "behind the wall"
    assert not covered_at(cov, 1.0, 7.0), "90 deg left: outside the field of view"
    assert not covered_at(cov, 0.5, 5.0), "behind the camera"
    assert not covered_at(cov, 5.5, 7.8), "35 deg left: outside the field of view"


@pytest.mark.parametrize("camera", [CAMERA, Camera(math.radians(60.0), 3.0, 9), Camera(math.radians(175.0), 2.0, 9)])
def test_view_cells_are_those_of_the_whole_disk_judged_cell_by_cell(camera):
    """The bearing index only skips work: the cells in view are the cells of the whole disk
    that pass the wedge and the exact tests, for headings all round (across +-pi too)."""
    from behaviours.coverage import wrap_angle_array
    from planning.passages import wall_distances
    grid = grid_with((3.0, 4.5, 3.2, 5.5), (6.0, 2.0, 7.0, 2.4))
    cov = CameraCoverage(grid, 0.1, 3)
    rng = np.random.default_rng(4)
    for yaw in list(np.linspace(-math.pi, math.pi, 25)) + list(rng.uniform(-4.0, 4.0, 15)):
        pose = Pose2D(float(rng.uniform(0.3, 9.7)), float(rng.uniform(0.3, 9.7)), float(yaw))
        dy, dx, bearing, d, slack = cov._disk(camera.range_m)
        r = cov.resolution
        ry, rx = int(math.floor(pose.y / r)), int(math.floor(pose.x / r))
        wedge = (np.abs(wrap_angle_array(bearing - pose.yaw)) <= camera.half_fov + slack) | (d <= 2.0 * r)
        iy, ix = dy[wedge] + ry, dx[wedge] + rx
        ok = (iy >= 0) & (iy < cov.shape[0]) & (ix >= 0) & (ix < cov.shape[1])
        iy, ix = iy[ok], ix[ok]
        cx, cy = cov.centres(iy, ix)
        dist = np.hypot(cx - pose.x, cy - pose.y)
        rel = wrap_angle_array(np.arctan2(cy - pose.y, cx - pose.x) - pose.yaw)
        inside = camera.in_fov(rel, dist) & (dist <= camera.range_m)
        iy, ix, rel, dist = iy[inside], ix[inside], rel[inside], dist[inside]
        reach = wall_distances(grid, pose.x, pose.y, np.linspace(-camera.half_fov, camera.half_fov, camera.rays)
                               + pose.yaw, camera.range_m)
        k = np.clip(np.rint((rel + camera.half_fov) / (2.0 * camera.half_fov) * (camera.rays - 1)).astype(np.int64),
                    0, camera.rays - 1)
        seen = dist <= reach[k]
        got = cov.in_view(pose, camera)
        assert np.array_equal(got[0], iy[seen]) and np.array_equal(got[1], ix[seen]), f"yaw {yaw:.3f}"


def test_wall_distances_treat_outside_the_map_as_a_wall():
    from planning.passages import wall_distances
    grid = grid_with((3.0, 4.5, 3.2, 5.5))
    d = wall_distances(grid, 1.0, 5.0, np.array([0.0, math.pi, math.pi / 2]), 20.0)
    assert d[0] == pytest.approx(2.0, abs=0.05)          # the short wall ahead
    assert d[1] == pytest.approx(0.95, abs=0.05)         # the map's edge wall behind
    far = wall_distances(grid, -2.0, 5.0, np.array([0.0]), 20.0)
    assert far[0] == 0.0, "a ray starting outside the map is in a wall at once"


def test_gather_coverage_marks_only_a_trusted_pose_and_starts_afresh_after_a_kidnap():
    grid = grid_with()
    robot = ScriptedRobot(pose=Pose2D(1.0, 5.0, 0.0))
    ctx = context(robot)
    ctx.grid = grid
    node = GatherCameraCoverage(ctx)
    set_bb(pose=PoseEstimate(robot.pose, 0.2, False, 0.0), lost=True)
    for _ in range(3):
        node.tick_once()
    cov = blackboard.read("camera_coverage")
    assert isinstance(cov, CameraCoverage) and not covered_at(cov, 3.0, 5.0), "a lost pose marks nothing"
    set_bb(pose=PoseEstimate(robot.pose, 1.0, True, 0.0), lost=False)
    for _ in range(3):
        node.tick_once()
    assert covered_at(blackboard.read("camera_coverage"), 3.0, 5.0)
    set_bb(observation_clear_request=1.0)
    node.tick_once()
    fresh = blackboard.read("camera_coverage")
    assert fresh is not cov and not covered_at(fresh, 3.0, 5.0), "put down elsewhere: nothing seen there"


# A corridor along x (free 4.7 < y < 7.5) with a side opening to the left of the robot (free
# 7.5 < y < 10 for 2.6 < x < 4.4); the robot at (2, 5) looks along +x at a single cone at
# (3.5, 5.6). Free cells near the cone in the opening, left of the view, have not been seen.
def corridor() -> OccupancyGrid:
    return grid_with((0.0, 0.0, 10.0, 4.7), (0.0, 7.5, 2.6, 10.0), (4.4, 7.5, 10.0, 10.0))


CONE = Point2D(3.5, 5.6)


def single_target(single: bool = True) -> Target:
    point = Point2D(3.5, 5.1)
    return Target(4, point, 0.0, Pose2D(4.05, 5.1, 0.0), 2, single_cone=single)


class Scene:
    """The peek over the scripted robot, the coverage marked from its pose every tick."""

    def __init__(self, single: bool = True, timeout_s: float | None = None, **peek):
        self.robot = ScriptedRobot(pose=Pose2D(2.0, 5.0, 0.0))
        self.events: list[dict] = []
        ctx = context(self.robot, config(peek=peek) if peek else None, self.events)
        ctx.grid = corridor()
        self.coverage = CameraCoverage(ctx.grid, 0.1, ctx.config.peek.coverage_ticks)
        self.peek = PeekForPartner(ctx)
        self.node = self.peek if timeout_s is None else ClockTimeout("peek timeout", self.peek, timeout_s,
                                                                     self.robot.now)
        set_bb(current_target=single_target(single), camera_coverage=self.coverage)
        self.yaws: list[float] = []
        self.look(3)

    def look(self, ticks: int) -> None:
        for _ in range(ticks):
            self.coverage.mark(self.robot.pose, CAMERA)
        set_bb(pose=PoseEstimate(self.robot.pose, 1.0, True, self.robot.t))

    def tick(self) -> Status:
        self.robot.advance(0.1)
        self.yaws.append(self.robot.pose.yaw)
        self.look(1)
        self.node.tick_once()
        return self.node.status

    def run(self, limit_s: float = 20.0) -> list[Status]:
        out = []
        for _ in range(int(limit_s / 0.1)):
            out.append(self.tick())
            if out[-1] != Status.RUNNING:
                break
        return out

    def ticks(self, n: int) -> list[Status]:
        return [self.tick() for _ in range(n)]

    def of(self, kind: str) -> list[dict]:
        return [e for e in self.events if e["type"] == kind]


def test_partner_cells_lie_left_in_the_opening_and_none_for_a_cone_seen_all_round():
    scene = Scene()
    cells = partner_cells(scene.coverage, scene.robot.pose, CONE, (Point2D(3.5, 5.1), Point2D(4.05, 5.1)),
                          CAMERA, 0.6, 2.5, 1.8)
    assert cells.count >= 8
    assert np.all(np.hypot(cells.x - CONE.x, cells.y - CONE.y) >= 0.6)
    assert np.all(np.hypot(cells.x - 2.0, cells.y - 5.0) <= 1.8)
    assert np.count_nonzero(cells.y > 5.0) > 0.8 * cells.count, "the right of the view is near a wall"
    assert np.any(cells.y > 6.0)
    for yaw in np.linspace(-math.pi, math.pi, 24, endpoint=False):
        for _ in range(3):
            scene.coverage.mark(Pose2D(2.0, 5.0, float(yaw)), CAMERA)
    after = partner_cells(scene.coverage, scene.robot.pose, CONE, (Point2D(3.5, 5.1),), CAMERA, 0.6, 2.5, 1.8)
    assert after.count == 0


def test_peek_turns_in_place_towards_the_unseen_cells_then_ends_and_does_not_repeat():
    scene = Scene()
    statuses = scene.run()
    assert statuses[0] == Status.RUNNING and statuses[-1] == Status.SUCCESS
    assert max(scene.yaws) > math.radians(30), "turned left, towards the opening"
    assert abs(scene.robot.pose.yaw) <= math.radians(3.0), "and back to the heading it started from"
    assert (scene.robot.pose.x, scene.robot.pose.y) == pytest.approx((2.0, 5.0)), "no translation"
    assert scene.robot.commands and all(v == 0.0 for _, v, _ in scene.robot.commands)
    assert all(abs(w) <= PeekConfig().turn_rate_rad_s + 1e-9 for _, _, w in scene.robot.commands)
    start, end = scene.of("peek_start"), scene.of("peek_end")
    assert len(start) == 1 and start[0]["target_id"] == 4 and start[0]["heading"] > 0.5
    assert len(end) == 1 and end[0]["status"] == "SUCCESS" and end[0]["target_id"] == 4
    assert scene.robot.last_command() == (0.0, 0.0)
    commands = len(scene.robot.commands)
    assert scene.ticks(10) == [Status.SUCCESS] * 10, "seen now, and at the same spot: no second peek"
    assert len(scene.robot.commands) == commands and len(scene.of("peek_start")) == 1


def test_no_peek_for_a_two_cone_gate_or_when_everything_near_the_cone_was_seen():
    gate = Scene(single=False)
    assert gate.ticks(10) == [Status.SUCCESS] * 10
    assert gate.robot.commands == [] and gate.of("peek_start") == []
    seen = Scene()
    for yaw in np.linspace(-math.pi, math.pi, 24, endpoint=False):
        for _ in range(3):
            seen.coverage.mark(Pose2D(2.0, 5.0, float(yaw)), CAMERA)
    assert seen.ticks(10) == [Status.SUCCESS] * 10
    assert seen.robot.commands == [] and seen.of("peek_start") == []
    few = Scene(min_cells=10_000)
    assert few.ticks(5) == [Status.SUCCESS] * 5 and few.robot.commands == []


def test_peek_preempted_stops_the_robot():
    scene = Scene()
    for _ in range(4):
        assert scene.tick() == Status.RUNNING
    assert scene.robot.last_command()[1] != 0.0, "turning"
    scene.node.stop(Status.INVALID)
    assert scene.robot.last_command() == (0.0, 0.0)
    assert scene.of("peek_end")[-1]["status"] == "INVALID"


def test_peek_is_bounded_by_the_clock_timeout():
    scene = Scene(timeout_s=0.5, pause_s=30.0)
    statuses = scene.run(5.0)
    assert statuses[-1] == Status.FAILURE
    assert 0.5 <= scene.robot.t <= 0.8
    assert scene.robot.last_command() == (0.0, 0.0)
    assert scene.of("peek_end")[-1]["status"] == "INVALID"


def test_peeks_per_target_are_capped():
    scene = Scene(max_peeks=1, min_travel_m=0.0)
    assert scene.run()[-1] == Status.SUCCESS
    scene.robot.pose = Pose2D(2.0, 5.0, 0.0)  # facing the cone again, the opening unseen again
    scene.coverage = CameraCoverage(scene.coverage.grid, 0.1, 3)
    set_bb(camera_coverage=scene.coverage)
    scene.look(3)
    assert scene.ticks(10) == [Status.SUCCESS] * 10
    assert len(scene.of("peek_start")) == 1
