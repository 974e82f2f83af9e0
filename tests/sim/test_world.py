"""World geometry: lidar ranges against hand-made rooms, cones below the scan plane, contact
distances and lines of sight."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mission.scenario import Obstacle
from mission.sim.lidar import Lidar
from mission.sim.params import LidarParams
from mission.sim.world import World, ray_boxes, ray_circles
from planning.geometry import Pose2D
from planning.rules import Cone
from tests.sim.worlds import RES, room


def exact_room_ranges(x, y, angles, x0, y0, x1, y1):
    """Distance from (x, y) inside the box [x0,x1]x[y0,y1] to its boundary along each angle."""
    c, s = np.cos(angles), np.sin(angles)
    with np.errstate(divide="ignore"):
        tx = np.where(c > 0, (x1 - x) / c, np.where(c < 0, (x0 - x) / c, np.inf))
        ty = np.where(s > 0, (y1 - y) / s, np.where(s < 0, (y0 - y) / s, np.inf))
    return np.minimum(tx, ty)


def test_static_ranges_match_the_room_walls():
    grid = room(10.0, 6.0)          # inner free space: [0.05, 9.95] x [0.05, 5.95]
    world = World(grid, [], [])
    angles = np.linspace(-math.pi, math.pi, 720, endpoint=False) + 0.0123
    for x, y in [(5.0, 3.0), (1.3, 4.7), (8.9, 0.6)]:
        r = world.cast(x, y, angles, 12.0)
        expect = exact_room_ranges(x, y, angles, RES, RES, 10.0 - RES, 6.0 - RES)
        assert np.all(np.isfinite(r))
        assert np.max(np.abs(r - expect)) < 0.005


def test_max_range_and_leaving_the_map_give_no_return():
    grid = room(30.0, 2.0)
    world = World(grid, [], [])
    r = world.cast(1.0, 1.0, np.array([0.0, math.pi]), 12.0)
    assert math.isinf(r[0])                  # the far wall is 28.9 m away
    assert r[1] == pytest.approx(1.0 - RES, abs=0.005)


def test_thin_diagonal_wall_does_not_leak():
    # a one-cell staircase wall touching only at corners
    grid = room(6.0, 6.0)
    occ = np.array(grid.occupied)
    for k in range(20, 100):
        occ[k, k] = True
    from planning.maps import OccupancyGrid
    world = World(OccupancyGrid.from_occupied(occ, RES), [], [])
    # from below-right of the diagonal, shoot across it in many directions
    angles = np.linspace(math.pi / 2 + 0.05, math.pi - 0.05, 400)
    r = world.cast(3.5, 2.5, angles, 12.0)
    hit_x = 3.5 + r * np.cos(angles)
    hit_y = 2.5 + r * np.sin(angles)
    # every ray must stop at the diagonal (y ~ x), never reach the far side
    assert np.all(hit_y - hit_x < 0.08)


def test_obstacles_are_seen_cones_are_not():
    grid = room(10.0, 6.0)
    cones = [Cone(3.0, 3.0, "red")]
    obstacles = [Obstacle(circle=(5.0, 3.0, 0.25)), Obstacle(box=(2.0, 4.0, 2.5, 4.5))]
    world = World(grid, cones, obstacles)
    r = world.cast(1.0, 3.0, np.array([0.0, math.atan2(1.25, 1.25)]), 12.0)
    assert r[0] == pytest.approx(5.0 - 0.25 - 1.0, abs=1e-6)   # the circle, through the cone
    # towards the box corner region: hits the box's lower-left part first
    assert r[1] < math.hypot(1.0, 1.0) + 0.01
    bare = World(grid, [], [])
    assert bare.cast(1.0, 3.0, np.array([0.0]), 12.0)[0] == pytest.approx(10.0 - RES - 1.0, abs=0.005)


def test_moving_obstacle_follows_its_path():
    grid = room(10.0, 6.0)
    mover = Obstacle(circle=(5.0, 1.0, 0.2), path=((5.0, 5.0),), speed=0.5)
    world = World(grid, [], [mover])
    world.set_time(4.0)  # 2 m up its path
    (oid, x, y, r), = world.moving_states()
    assert (oid, x, y, r) == (0, 5.0, 3.0, 0.2)
    rng = world.cast(1.0, 3.0, np.array([0.0]), 12.0)[0]
    assert rng == pytest.approx(5.0 - 0.2 - 1.0, abs=1e-6)
    world.set_time(0.0)
    assert world.cast(1.0, 3.0, np.array([0.0]), 12.0)[0] > 8.0


def test_ray_helpers_against_dense_sampling():
    a = np.linspace(-math.pi, math.pi, 1440, endpoint=False)
    c, s = np.cos(a), np.sin(a)
    ts = np.arange(0.0, 5.0, 0.001)
    px, py = ts[None, :] * c[:, None], ts[None, :] * s[:, None]
    inside = (px >= 1.0) & (px <= 2.0) & (py >= -0.5) & (py <= 0.5)
    brute = np.where(inside.any(1), ts[np.argmax(inside, 1)], np.inf)
    got = ray_boxes(0.0, 0.0, c, s, np.array([[1.0, -0.5, 2.0, 0.5]]))
    assert np.array_equal(np.isfinite(brute), np.isfinite(got))
    ok = np.isfinite(brute)
    assert np.max(np.abs(brute[ok] - got[ok])) < 0.0015
    inside = px ** 2 + (py - 3.0) ** 2 <= 0.25
    brute = np.where(inside.any(1), ts[np.argmax(inside, 1)], np.inf)
    got = ray_circles(0.0, 0.0, c, s, np.array([[0.0, 3.0, 0.5]]))
    ok = np.isfinite(brute)
    assert np.array_equal(ok, np.isfinite(got))
    assert np.max(np.abs(brute[ok] - got[ok])) < 0.0015


def test_lidar_scan_noise_limits_and_frame():
    grid = room(10.0, 6.0)
    world = World(grid, [], [])
    lidar = Lidar(LidarParams(beams=360, sigma=0.03), np.random.default_rng(3))
    pose = Pose2D(5.0, 3.0, math.pi / 2)   # facing +y: beam at angle 0 (base x) hits the top wall
    scan = lidar.scan(world, pose, 1.5)
    assert scan.stamp == 1.5 and scan.ranges.shape == (360,)
    expect = exact_room_ranges(5.0, 3.0, scan.angles + pose.yaw, RES, RES, 10.0 - RES, 6.0 - RES)
    err = scan.ranges - expect
    assert abs(err.mean()) < 0.01 and 0.02 < err.std() < 0.04
    i0 = int(np.argmin(np.abs(scan.angles)))
    assert scan.ranges[i0] == pytest.approx(2.95, abs=0.12)
    assert scan.clearance() == pytest.approx(2.95, abs=0.12)
    pts = scan.points_base()
    assert pts.shape == (360, 2)
    # readings below range_min are no returns
    close = Lidar(LidarParams(range_min=3.5, sigma=0.0), np.random.default_rng(0)).scan(world, pose, 0.0)
    assert not np.isfinite(close.ranges[i0])


def test_contact_distances():
    grid = room(10.0, 6.0)
    world = World(grid, [Cone(3.0, 3.0, "yellow")],
                  [Obstacle(circle=(6.0, 3.0, 0.3)), Obstacle(box=(8.0, 2.0, 8.5, 4.0))])
    gap, what = world.clearance(5.0, 5.75, 0.17)   # exact near walls
    assert gap == pytest.approx(6.0 - RES - 5.75 - 0.17, abs=1e-9) and what is None
    gap, _ = world.clearance(5.0, 4.5, 0.17)        # far: a lower bound, still positive
    assert 0.0 < gap <= 6.0 - RES - 4.5 - 0.17
    gap, what = world.clearance(0.2, 3.0, 0.17)
    assert gap <= 0.0 and what.kind == "wall"
    gap, what = world.clearance(3.2, 3.0, 0.17)
    assert gap == pytest.approx(0.2 - 0.075 - 0.17) and what.kind == "cone" and what.index == 0
    gap, what = world.clearance(5.6, 3.0, 0.17)
    assert gap < 0.0 and what.kind == "obstacle" and what.index == 0
    gap, what = world.clearance(7.9, 3.0, 0.17)
    assert gap < 0.0 and what.kind == "obstacle" and what.index == 1


def test_line_of_sight_walls_and_obstacles():
    grid = room(10.0, 6.0, walls=[(4.9, 0.0, 5.1, 4.0)])   # a wall from the floor to y = 4
    world = World(grid, [], [Obstacle(circle=(2.0, 5.0, 0.3))])
    assert not world.line_of_sight(3.0, 2.0, 7.0, 2.0)
    assert world.line_of_sight(3.0, 4.5, 7.0, 4.5)
    assert not world.line_of_sight(1.0, 5.0, 3.0, 5.0)
    assert world.line_of_sight(1.0, 4.5, 3.0, 4.5)
    # a target right against a wall is visible when only its last centimetres touch it
    assert world.line_of_sight(3.0, 2.0, 4.85, 2.0, stop_short=0.1)
