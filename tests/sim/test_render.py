"""The rendered OAK-D camera (mission.sim.render): geometry against the pinhole model,
occlusion, depth realism, determinism, bad input, and the colour detector on its images."""
from __future__ import annotations

import math
from dataclasses import replace

import cv2
import numpy as np
import pytest

from planning.errors import InputError
from mission.sim.render import (BAND, BOX, CEILING, CONE_MATERIAL0, CONE_COLOURS, CYLINDER, FLOOR, WALL,
                                RenderParams, cast_walls, render_layers, render_rgbd)
from perception.camera import CameraModel
from planning.geometry import Pose2D
from planning.maps import OccupancyGrid, default_map_path, load_map
from planning.rules import Cone

CAM = CameraModel()
CLEAN = RenderParams.clean()
R0, RT, HC = CLEAN.cone_base_radius_m, CLEAN.cone_top_radius_m, CLEAN.cone_height_m


def empty_grid(w_m=20.0, h_m=10.0, res=0.05, origin=(-5.0, -5.0)):
    return OccupancyGrid.from_occupied(np.zeros((int(round(h_m / res)), int(round(w_m / res))), bool),
                                       res, origin)


def grid_with_wall_at_x(x_wall, res=0.05, origin=(-5.0, -5.0), w_m=20.0, h_m=10.0, thick=0.2):
    """An open grid with a wall (x_wall <= x < x_wall + thick) across its whole height."""
    occ = np.zeros((int(round(h_m / res)), int(round(w_m / res))), bool)
    i0 = int(round((x_wall - origin[0]) / res))
    occ[:, i0:i0 + int(round(thick / res))] = True
    return OccupancyGrid.from_occupied(occ, res, origin)


def world_cone(pose: Pose2D, X: float, Y: float, colour: str, camera=CAM) -> Cone:
    """A cone at camera-frame floor position (X forward, Y left) of a camera on ``pose``."""
    p = pose.transform_point(X + camera.mount_x, Y + camera.mount_y)
    return Cone(p.x, p.y, colour)


def analytic_box(X, Y, camera=CAM):
    """The cone's silhouette box from CameraModel.project: sides at the base radius, bottom at
    the base's nearest point, top at the top's farthest point (RGB pixels, edges)."""
    h = camera.mount_z
    u_left, _ = camera.project(X, Y + R0, -h)
    u_right, _ = camera.project(X, Y - R0, -h)
    _, v_bottom = camera.project(X - R0, Y, -h)
    _, v_top = camera.project(X + RT, Y, HC - h)
    return u_left, v_top, u_right, v_bottom


def pixel_box(mask):
    ys, xs = np.nonzero(mask)
    assert xs.size, "no pixels"
    return xs.min(), ys.min(), xs.max() + 1, ys.max() + 1


def cone_mask_from_bgr(bgr):
    """Saturated pixels: the cone's colour (not the white band, the grey floor or white walls)."""
    hsv = cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)
    return (hsv[:, :, 1] > 100) & (hsv[:, :, 2] > 50)


# --- shapes, determinism ---------------------------------------------------------------------

def test_shapes_and_dtypes_follow_the_camera_model():
    grid = load_map(default_map_path())
    bgr, depth = render_rgbd(grid, [Cone(11.0, 13.5, "red")], [("box", (13.0, 12.0, 13.5, 12.5))],
                             Pose2D(8.5, 13.0, 0.0), CAM, np.random.default_rng(0))
    assert bgr.shape == (400, 400, 3) and bgr.dtype == np.uint8
    assert depth.shape == (720, 1280) and depth.dtype == np.uint16
    small = CameraModel(fx=161.0, fy=214.7, cx=100.0, cy=100.0, width=200, height=200,
                        depth_width=640, depth_height=360)
    bgr, depth = render_rgbd(grid, [], [], Pose2D(8.5, 13.0, 0.0), small, np.random.default_rng(0))
    assert bgr.shape == (200, 200, 3) and depth.shape == (360, 640)


def test_same_seed_same_images_other_seed_other_noise():
    grid = load_map(default_map_path())
    args = (grid, [Cone(11.0, 13.5, "red"), Cone(11.0, 12.5, "yellow")], [("circle", (13.0, 13.0, 0.2))],
            Pose2D(8.5, 13.0, 0.05), CAM)
    a = render_rgbd(*args, np.random.default_rng(42))
    b = render_rgbd(*args, np.random.default_rng(42))
    c = render_rgbd(*args, np.random.default_rng(43))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert not np.array_equal(a[0], c[0]) and not np.array_equal(a[1], c[1])
    # the clean sensor uses no randomness at all
    d = render_rgbd(*args, np.random.default_rng(1), CLEAN)
    e = render_rgbd(*args, np.random.default_rng(2), CLEAN)
    assert np.array_equal(d[0], e[0]) and np.array_equal(d[1], e[1])


def _frames(rng, n=6):
    grid = load_map(default_map_path())
    cones = [Cone(11.0, 13.5, "red"), Cone(11.0, 12.5, "yellow")]
    return [render_rgbd(grid, cones, [("circle", (13.0, 13.0, 0.2))], Pose2D(7.0 + 0.5 * i, 13.0, 0.1 * i),
                        CAM, rng) for i in range(n)]


def test_rgb_beside_depth_on_a_thread_gives_the_images_of_one_thread(monkeypatch):
    import mission.sim.render as render
    from mission.sim.render_sensor import sensor_depth, sensor_rgb

    rng_a, rng_b = np.random.default_rng(5), np.random.default_rng(5)
    threaded = _frames(rng_a)
    assert render._rgb_worker() is not None            # the worker ran (two or more cores here)
    monkeypatch.setattr(render, "_rgb_worker", lambda: None)
    serial = _frames(rng_b)
    for (ba, da), (bb, db) in zip(threaded, serial):
        assert np.array_equal(ba, bb) and np.array_equal(da, db)
    assert rng_a.bit_generator.random_raw() == rng_b.bit_generator.random_raw()   # same draws
    # and both equal the sensors called one after the other (RGB first)
    grid = load_map(default_map_path())
    cones = [Cone(11.0, 13.5, "red"), Cone(11.0, 12.5, "yellow")]
    layers = render_layers(grid, cones, [], Pose2D(8.0, 13.0, 0.0), CAM)
    rng_c, rng_d = np.random.default_rng(9), np.random.default_rng(9)
    bgr = sensor_rgb(layers, rng_c)
    depth = sensor_depth(layers, CAM, rng_c)
    b2, d2 = render_rgbd(grid, cones, [], Pose2D(8.0, 13.0, 0.0), CAM, rng_d)
    assert np.array_equal(bgr, b2) and np.array_equal(depth, d2)


def test_a_forked_child_renders_with_a_worker_of_its_own():
    import multiprocessing as mp

    import mission.sim.render as render
    if "fork" not in mp.get_all_start_methods():
        pytest.skip("no fork on this platform")
    render._rgb_worker()                                 # the parent's worker exists before the fork
    parent = _frames(np.random.default_rng(3), n=2)
    with mp.get_context("fork").Pool(1) as pool:
        child = pool.apply_async(_child_frames).get(timeout=60)   # a stale worker would hang here
    for (ba, da), (bb, db) in zip(parent, child):
        assert np.array_equal(ba, bb) and np.array_equal(da, db)


def _child_frames():
    return _frames(np.random.default_rng(3), n=2)


# --- geometry against the pinhole model --------------------------------------------------------

@pytest.mark.parametrize("X,Y,yaw", [(2.0, 0.0, 0.0), (1.2, 0.25, 0.0), (3.5, -0.4, 0.7), (5.0, 0.3, -2.5)])
def test_cone_projects_where_the_camera_model_says(X, Y, yaw):
    grid = empty_grid(40.0, 40.0, origin=(-20.0, -20.0))
    pose = Pose2D(1.0, -2.0, yaw)
    cone = world_cone(pose, X, Y, "red")
    bgr, _ = render_rgbd(grid, [cone], [], pose, CAM, np.random.default_rng(0), CLEAN)
    want = analytic_box(X, Y)
    got = pixel_box(cone_mask_from_bgr(bgr))
    assert np.allclose(got, want, atol=1.6), (got, want)
    layers = render_layers(grid, [cone], [], pose, CAM, CLEAN)
    assert np.allclose(pixel_box(layers.object_id == 0), want, atol=1.6)


def test_cone_has_a_white_band_in_its_middle_and_tapers_upward():
    grid = empty_grid()
    pose = Pose2D(0.0, 0.0, 0.0)
    layers = render_layers(grid, [world_cone(pose, 1.0, 0.0, "blue")], [], pose, CAM, CLEAN)
    cone = layers.object_id == 0
    rows = np.nonzero(cone.any(axis=1))[0]
    band_rows = np.nonzero((layers.material == BAND).any(axis=1))[0]
    assert band_rows.size > 0
    frac = (rows.max() - band_rows.mean()) / (rows.max() - rows.min())
    assert CLEAN.band_low - 0.1 < frac < CLEAN.band_high + 0.1
    widths = cone.sum(axis=1)[rows]
    n = len(rows) // 4
    assert widths[:n].mean() < 0.5 * widths[-n:].mean()
    assert set(np.unique(layers.material[cone])) == {BAND, CONE_MATERIAL0 + CONE_COLOURS.index("blue")}


def test_camera_mount_offset_moves_the_viewpoint():
    grid = empty_grid()
    pose = Pose2D(0.0, 0.0, 0.0)
    cam = replace(CAM, mount_x=0.3)
    cone = Cone(2.3, 0.0, "red")                # 2.0 m in front of the camera
    bgr, _ = render_rgbd(grid, [cone], [], pose, cam, np.random.default_rng(0), CLEAN)
    assert np.allclose(pixel_box(cone_mask_from_bgr(bgr)), analytic_box(2.0, 0.0, cam), atol=1.6)


def test_wall_depth_is_along_the_optical_axis_and_floor_rows_follow_the_camera_height():
    grid = grid_with_wall_at_x(6.0)
    layers = render_layers(grid, [], [], Pose2D(0.0, 0.0, 0.0), CAM, CLEAN)
    wall = layers.material == WALL
    assert wall.sum() > 0.3 * wall.size
    assert np.allclose(layers.depth_m[wall], 6.0, atol=1e-4)       # a plane at X = 6: same depth
    # floor rows: X = fy * h / (v + 0.5 - cy)
    col = 200
    for v in (260, 300, 399):
        assert layers.material[v, col] == FLOOR
        assert layers.depth_m[v, col] == pytest.approx(CAM.fy * CAM.mount_z / (v + 0.5 - CAM.cy), rel=1e-4)
    # wall foot and top rows
    foot = CAM.cy + CAM.fy * CAM.mount_z / 6.0
    top = CAM.cy - CAM.fy * (CLEAN.wall_height_m - CAM.mount_z) / 6.0
    rows = np.nonzero(wall[:, col])[0]
    assert abs(rows.max() + 1 - foot) <= 1.0 and abs(rows.min() - top) <= 1.0
    assert layers.material[0, col] == CEILING
    # the uint16 image: 3000 mm on the wall (rounded), aligned by scaling
    _, depth = render_rgbd(grid, [], [], Pose2D(0.0, 0.0, 0.0), CAM, np.random.default_rng(0), CLEAN)
    ud, vd = CAM.rgb_to_depth_px(200.5, 200.5)
    assert depth[int(vd), int(ud)] == 6000
    ud, vd = CAM.rgb_to_depth_px(200.5, 300.5)
    assert depth[int(vd), int(ud)] == round(1000 * CAM.fy * CAM.mount_z / 100.5)


def test_oblique_wall_depth_matches_the_ray_geometry():
    grid = grid_with_wall_at_x(3.0)
    yaw = 0.4
    layers = render_layers(grid, [], [], Pose2D(0.0, 0.0, yaw), CAM, CLEAN)
    u = np.arange(CAM.width) + 0.5
    Y = -(u - CAM.cx) / CAM.fx
    dxw = math.cos(yaw) - math.sin(yaw) * Y      # world x per metre of optical depth
    want = 3.0 / dxw
    v = 210                                       # a row just below the horizon: wall everywhere
    wall = layers.material[v] == WALL
    assert wall.sum() > 300
    assert np.allclose(layers.depth_m[v][wall], want[wall], rtol=1e-4)


def test_cast_walls_agrees_with_dense_sampling_on_a_random_grid():
    rng = np.random.default_rng(5)
    occ = rng.random((60, 80)) < 0.04
    grid = OccupancyGrid.from_occupied(occ, 0.1, (-1.0, -2.0))
    ox, oy = 2.33, 1.17
    occ[grid.world_to_cell(ox, oy)[::-1]] = False
    grid = OccupancyGrid.from_occupied(occ, 0.1, (-1.0, -2.0))
    ang = rng.uniform(-math.pi, math.pi, 300)
    ang[:4] = (0.0, math.pi / 2, math.pi, -math.pi / 2)          # axis-aligned rays too
    dx, dy = np.cos(ang) * 1.3, np.sin(ang) * 1.3                 # not unit: t is scaled
    t, face = cast_walls(grid, ox, oy, dx, dy, 100.0)
    s = np.arange(1, 12000) * 0.0005                              # metres along the unit ray
    for i in range(ang.size):
        x = ox + np.cos(ang[i]) * s
        y = oy + np.sin(ang[i]) * s
        ix, iy = grid.world_to_cell(x, y)
        inside = grid.in_bounds(ix, iy)
        hit = np.zeros_like(inside)
        hit[inside] = occ[iy[inside], ix[inside]]
        if hit.any():
            want = s[np.argmax(hit)] / 1.3
            assert t[i] == pytest.approx(want, abs=0.0006 / 1.3), i
        else:
            assert not np.isfinite(t[i]) or t[i] * 1.3 > s[-1]
    assert set(np.unique(face)) <= {0, 1}


def test_cast_walls_skipping_to_the_first_rectangle_equals_crossing_every_cell(monkeypatch):
    from mission.sim import render_geometry
    rng = np.random.default_rng(11)
    cases = []
    for _ in range(40):
        occ = rng.random((70, 90)) < rng.choice([0.01, 0.05])
        occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
        grid = OccupancyGrid.from_occupied(occ, 0.05, (-1.0, -2.0))
        ox = -1.0 + 0.05 * (rng.integers(0, 90) if rng.random() < 0.3 else rng.uniform(0, 90))
        oy = -2.0 + rng.uniform(0, 70) * 0.05
        yaw, half = rng.uniform(-math.pi, math.pi), rng.uniform(0.1, 1.2)
        ycol = np.tan(np.linspace(half, -half, 200))
        dx, dy = math.cos(yaw) - math.sin(yaw) * ycol, math.sin(yaw) + math.cos(yaw) * ycol
        cases.append((grid, ox, oy, dx, dy, cast_walls(grid, ox, oy, dx, dy, 60.0)))
    monkeypatch.setattr(render_geometry, "_MAX_RECTS", -1)         # every ray from its start
    for grid, ox, oy, dx, dy, (t, face) in cases:
        t_all, face_all = cast_walls(grid, ox, oy, dx, dy, 60.0)
        assert np.array_equal(t, t_all) and np.array_equal(face, face_all)


def test_camera_outside_the_map_and_no_walls_give_floor_and_ceiling_to_the_horizon():
    grid = empty_grid(2.0, 2.0, origin=(0.0, 0.0))
    for pose in (Pose2D(-3.0, 1.0, 0.0), Pose2D(1.0, 1.0, 1.0)):
        layers = render_layers(grid, [], [], pose, CAM, CLEAN)
        assert set(np.unique(layers.material)) <= {FLOOR, CEILING, WALL}
        assert (layers.material[CAM.height // 2 + 5:] == FLOOR).all()


# --- occlusion ------------------------------------------------------------------------------

def test_wall_in_front_occludes_a_cone_behind_it():
    pose = Pose2D(0.0, 0.0, 0.0)
    cone = world_cone(pose, 4.0, 0.0, "red")
    bgr_open, _ = render_rgbd(empty_grid(), [cone], [], pose, CAM, np.random.default_rng(0), CLEAN)
    assert cone_mask_from_bgr(bgr_open).sum() > 50
    walled = grid_with_wall_at_x(3.0)
    bgr, depth = render_rgbd(walled, [cone], [], pose, CAM, np.random.default_rng(0), CLEAN)
    assert cone_mask_from_bgr(bgr).sum() == 0
    assert (render_layers(walled, [cone], [], pose, CAM, CLEAN).object_id < 0).all()
    # a cone in front of the wall is seen, its depth in front of the wall's
    near = world_cone(pose, 2.0, 0.0, "yellow")
    layers = render_layers(walled, [cone, near], [], pose, CAM, CLEAN)
    assert not (layers.object_id == 0).any() and (layers.object_id == 1).sum() > 100
    assert layers.depth_m[layers.object_id == 1].max() < 2.0


def test_obstacles_occlude_cones_and_have_the_right_depth():
    pose = Pose2D(0.0, 0.0, 0.0)
    cone = world_cone(pose, 3.0, 0.0, "green")
    box = ("box", (1.5, -0.3, 1.9, 0.3))
    layers = render_layers(empty_grid(), [cone], [box], pose, CAM, CLEAN)
    assert (layers.object_id < 0).all()
    on = layers.material == BOX
    assert np.allclose(layers.depth_m[on & (np.abs(np.arange(400) + 0.5 - 200)[None, :] < 60)], 1.5, atol=1e-4)
    # its top at obstacle_height_m
    col = 200
    rows = np.nonzero(on[:, col])[0]
    assert abs(rows.min() - (CAM.cy - CAM.fy * (CLEAN.obstacle_height_m - CAM.mount_z) / 1.5)) <= 1.0
    # a cylinder: depth at its centre column = distance - radius; colours differ from the box
    layers = render_layers(empty_grid(), [], [("circle", (2.0, 0.0, 0.25))], pose, CAM, CLEAN)
    assert layers.material[220, 200] == CYLINDER
    assert layers.depth_m[220, 200] == pytest.approx(1.75, abs=2e-3)
    assert CLEAN.box_bgr != CLEAN.cylinder_bgr


def test_obstacle_pixels_only_in_the_columns_that_see_an_obstacle():
    # a principal point on a pixel centre puts a row exactly at the horizon (Z = 0)
    cam = CameraModel(cy=200.5)
    box = ("box", (1.5, -0.3, 1.9, 0.3))
    layers = render_layers(empty_grid(), [], [box], Pose2D(0.0, 0.0, 0.0), cam, CLEAN)
    on = layers.material == BOX
    assert on.any() and np.isfinite(layers.depth_m[on]).all()
    cols = np.flatnonzero(on.any(axis=0))
    assert cols.size == cols[-1] - cols[0] + 1 < 200


def test_obstacles_outside_the_fan_are_culled_without_changing_a_pixel(monkeypatch):
    """Culling the obstacles no column ray meets (behind, beside the field of view) only skips
    work: every layer equals the cast of all of them, for obstacles all round the camera, at
    the fan's edges and with the camera inside one."""
    import mission.sim.render as render
    rng = np.random.default_rng(11)
    grid = empty_grid(w_m=30.0, h_m=30.0, origin=(-15.0, -15.0))
    pose = Pose2D(0.0, 0.0, 0.4)
    edge = math.atan(float(render._pixel_rays(CAM)[0].max()))      # the outer columns' bearing
    obstacles = [("box", (-0.5, -0.5, 0.5, 0.5))]                     # holds the camera
    for bearing in list(np.linspace(-math.pi, math.pi, 24, endpoint=False)) + [edge + 0.1, -edge - 0.1]:
        dist, r = float(rng.uniform(1.0, 8.0)), float(rng.uniform(0.1, 0.6))
        x, y = dist * math.cos(pose.yaw + bearing), dist * math.sin(pose.yaw + bearing)
        obstacles.append(("circle", (x, y, r)) if rng.random() < 0.5 else ("box", (x - r, y - r, x + r, y + r)))
    for k in range(len(obstacles)):
        scene = obstacles[k:k + 1] if k else obstacles[1:]
        culled = render_layers(grid, [], scene, pose, CAM, CLEAN)
        with monkeypatch.context() as m:
            m.setattr(render, "_obstacles_in_fan", lambda boxes, circles, rays: (boxes, circles))
            every = render_layers(grid, [], scene, pose, CAM, CLEAN)
        for name in ("depth_m", "material", "shade"):
            assert np.array_equal(getattr(culled, name), getattr(every, name)), (k, name)
    boxes, circles = render.parse_obstacles(obstacles)
    kept = render._obstacles_in_fan(boxes, circles, render._camera_rays(pose, CAM))
    assert 0 < kept[0].shape[0] + kept[1].shape[0] < len(obstacles), "some culled, some kept"


def test_nearer_cone_hides_the_one_behind():
    pose = Pose2D(0.0, 0.0, 0.0)
    near, far = world_cone(pose, 1.5, 0.0, "blue"), world_cone(pose, 2.5, 0.0, "red")
    layers = render_layers(empty_grid(), [far, near], [], pose, CAM, CLEAN)
    far_only = render_layers(empty_grid(), [far], [], pose, CAM, CLEAN).object_id == 0
    # the far cone's silhouette lies within the near one's, apart from its tip
    seen = (layers.object_id == 0) & far_only
    assert seen.sum() < 0.25 * far_only.sum()


# --- depth realism ----------------------------------------------------------------------------

def roi_median(depth, box, camera=CAM, frac=1.0 / 8.0):
    x1, y1, x2, y2 = box
    cu, cv = (x1 + x2) / 2, (y1 + y2) / 2
    hw, hh = (x2 - x1) * frac / 2, (y2 - y1) * frac / 2
    u1, v1 = camera.rgb_to_depth_px(cu - hw, cv - hh)
    u2, v2 = camera.rgb_to_depth_px(cu + hw, cv + hh)
    roi = depth[int(v1):int(math.ceil(v2)), int(u1):int(math.ceil(u2))]
    vals = roi[roi > 0]
    return float(np.median(vals)) / 1000.0 if vals.size else None


@pytest.mark.parametrize("X", [1.0, 2.0, 3.5, 5.0])
def test_cone_depth_at_the_centre_roi_and_the_foot_equals_its_distance(X):
    pose = Pose2D(0.0, 0.0, 0.0)
    cone = world_cone(pose, X, 0.0, "red")
    params = RenderParams(bleed_max=0.0)           # noise, holes, glare on; no wall behind anyway
    errs = []
    for seed in range(3):
        bgr, depth = render_rgbd(empty_grid(), [cone], [], pose, CAM, np.random.default_rng(seed), params)
        box = pixel_box(cone_mask_from_bgr(bgr))
        # the ROI at the box centre sees the front surface at about mid height
        v_mid = (box[1] + box[3]) / 2
        z_mid = CAM.mount_z - (v_mid + 0.5 - CAM.cy) * X / CAM.fy
        surface = X - (R0 - (R0 - RT) * z_mid / HC)
        got = roi_median(depth, box)
        assert got is not None
        errs.append(got - surface)
    sigma = CLEAN.depth_noise_k * 0 + RenderParams().depth_noise_k * X * X
    assert abs(np.mean(errs)) < 3 * sigma + 0.006, errs
    # foot: the bottom-centre pixel row sees the base front at X - R0 (clean sensor)
    layers = render_layers(empty_grid(), [cone], [], pose, CAM, CLEAN)
    rows = np.nonzero((layers.object_id == 0)[:, 200])[0]
    assert layers.depth_m[rows.max(), 200] == pytest.approx(X - R0, abs=0.01)


def test_depth_noise_grows_with_distance_and_stops_beyond_the_range():
    params = RenderParams(hole_fraction=0.0, edge_hole_px=0, glare=0.0, bleed_max=0.0)
    stds = {}
    for d in (1.5, 5.0):
        _, depth = render_rgbd(grid_with_wall_at_x(d), [], [], Pose2D(0.0, 0.0, 0.0), CAM,
                               np.random.default_rng(7), params)
        patch = depth[100:300, 400:880].astype(float) / 1000.0     # wall at the horizon rows
        assert (patch > 0).all()
        stds[d] = patch.std()
        assert abs(patch.mean() - d) < 0.01
        assert stds[d] == pytest.approx(0.002 * d * d, rel=0.25)
    assert stds[5.0] > 5 * stds[1.5]
    _, depth = render_rgbd(grid_with_wall_at_x(12.5, w_m=30.0), [], [], Pose2D(0.0, 0.0, 0.0), CAM,
                           np.random.default_rng(7), params)
    assert (depth[270:350, 600:680] == 0).all()                    # wall rows, 12.5 m away
    assert (depth[700:, 600:680] > 0).all()                        # near floor


def test_holes_at_random_blobs_and_at_depth_discontinuities():
    pose = Pose2D(0.0, 0.0, 0.0)
    cone = world_cone(pose, 1.5, 0.0, "red")
    grid = grid_with_wall_at_x(4.0)
    only_holes = RenderParams(depth_noise_k=0.0, glare=0.0, bleed_max=0.0, edge_hole_px=0, hole_fraction=0.05)
    _, depth = render_rgbd(grid, [], [], pose, CAM, np.random.default_rng(3), only_holes)
    frac = (depth == 0).mean()
    assert 0.02 < frac < 0.1
    edges = RenderParams(depth_noise_k=0.0, glare=0.0, bleed_max=0.0, hole_fraction=0.0, edge_hole_px=1)
    _, depth = render_rgbd(grid, [cone], [], pose, CAM, np.random.default_rng(3), edges)
    _, clean = render_rgbd(grid, [cone], [], pose, CAM, np.random.default_rng(3), CLEAN)
    holes = (depth == 0) & (clean > 0)
    assert holes.any()
    # every hole lies at the cone's outline: within 4 depth pixels of a depth jump
    jump = np.zeros_like(holes)
    c = clean.astype(float)
    jump[:, 1:] |= np.abs(np.diff(c, axis=1)) > 0.05 * np.minimum(c[:, 1:], c[:, :-1])
    jump[1:, :] |= np.abs(np.diff(c, axis=0)) > 0.05 * np.minimum(c[1:, :], c[:-1, :])
    near_jump = cv2.dilate(jump.astype(np.uint8), np.ones((9, 9), np.uint8)) > 0
    assert (holes & ~near_jump).sum() == 0


def test_glare_on_white_walls_is_worse_close_and_frontal():
    params = RenderParams(depth_noise_k=0.0, hole_fraction=0.0, edge_hole_px=0, bleed_max=0.0)

    def corrupted(d, yaw):
        grid = grid_with_wall_at_x(d)
        pose = Pose2D(0.0, 0.0, yaw)
        layers = render_layers(grid, [], [], pose, CAM, params)
        wall = cv2.resize(layers.material, (CAM.depth_width, CAM.depth_height),
                          interpolation=cv2.INTER_NEAREST_EXACT) == WALL
        truth = cv2.resize(layers.depth_m, (CAM.depth_width, CAM.depth_height),
                           interpolation=cv2.INTER_NEAREST_EXACT)
        fr = []
        for seed in range(4):
            _, depth = render_rgbd(grid, [], [], pose, CAM, np.random.default_rng(seed), params)
            bad = (depth == 0) | (np.abs(depth / 1000.0 - truth) > 0.05 * truth)
            fr.append(bad[wall].mean())
        return float(np.mean(fr))

    close_frontal = corrupted(0.8, 0.0)
    far_frontal = corrupted(3.5, 0.0)
    close_oblique = corrupted(0.8, 1.0)
    assert close_frontal > 0.08
    assert far_frontal < 0.5 * close_frontal
    assert close_oblique < 0.5 * close_frontal
    off = RenderParams(depth_noise_k=0.0, hole_fraction=0.0, edge_hole_px=0, bleed_max=0.0, glare=0.0)
    _, depth = render_rgbd(grid_with_wall_at_x(0.8), [], [], Pose2D(0.0, 0.0, 0.0), CAM,
                           np.random.default_rng(0), off)
    assert (depth[:, :] > 0).all()


def test_far_cone_in_front_of_a_white_wall_takes_some_wall_depth():
    pose = Pose2D(0.0, 0.0, 0.0)
    cone = world_cone(pose, 6.0, 0.0, "red")
    grid = grid_with_wall_at_x(7.0)
    base = dict(depth_noise_k=0.0, hole_fraction=0.0, edge_hole_px=0, glare=0.0)
    layers = render_layers(grid, [cone], [], pose, CAM, CLEAN)
    cone_px = cv2.resize((layers.object_id == 0).astype(np.uint8), (CAM.depth_width, CAM.depth_height),
                         interpolation=cv2.INTER_NEAREST_EXACT) > 0
    _, depth = render_rgbd(grid, [cone], [], pose, CAM, np.random.default_rng(1), RenderParams(bleed_max=0.5, **base))
    at_wall = np.abs(depth[cone_px] / 1000.0 - 7.0) < 0.01
    assert 0.0 < at_wall.mean() < 0.6
    _, depth = render_rgbd(grid, [cone], [], pose, CAM, np.random.default_rng(1), RenderParams(bleed_max=0.0, **base))
    assert not (np.abs(depth[cone_px] / 1000.0 - 7.0) < 0.01).any()


# --- RGB -------------------------------------------------------------------------------------

def test_bright_light_washes_out_the_colours():
    pose = Pose2D(0.0, 0.0, 0.0)
    cone = world_cone(pose, 1.5, 0.0, "yellow")
    sats = []
    for wash in (0.0, 0.4):
        bgr, _ = render_rgbd(empty_grid(), [cone], [], pose, CAM, np.random.default_rng(0),
                             RenderParams.clean(exposure=1.2 if wash else 1.0, wash=wash))
        layers = render_layers(empty_grid(), [cone], [], pose, CAM, CLEAN)
        body = layers.material == CONE_MATERIAL0 + CONE_COLOURS.index("yellow")
        sats.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2HSV)[:, :, 1][body].mean())
    assert sats[1] < 0.75 * sats[0]


def test_rgb_noise_is_mild_and_walls_are_bright():
    grid = grid_with_wall_at_x(2.0)
    bgr, _ = render_rgbd(grid, [], [], Pose2D(0.0, 0.0, 0.0), CAM, np.random.default_rng(0), RenderParams())
    patch = bgr[150:190, 150:250].astype(float)
    assert patch.mean() > 190
    assert 0.5 < patch[:, :, 1].std() < 5.0


# --- bad input -------------------------------------------------------------------------------

@pytest.mark.parametrize("bad", [("box", (1, 2, 3)), ("triangle", (1, 2, 3)), ("circle", (1, 2, -1)),
                                 ("circle", (1, float("nan"), 0.2)), "box"])
def test_bad_obstacles_raise_an_input_error_naming_the_field(bad):
    with pytest.raises(InputError) as err:
        render_rgbd(empty_grid(), [], [("box", (0, 0, 1, 1)), bad], Pose2D(0.0, 0.0, 0.0), CAM,
                    np.random.default_rng(0))
    assert "obstacles[1]" in err.value.one_line()
    assert "\n" not in err.value.one_line()


# --- the perception pipeline on rendered frames --------------------------------------------------

def _detector():
    from perception.detectors import make_detector
    return make_detector("color")


@pytest.mark.parametrize("X", [1.0, 2.0, 3.0, 4.0, 5.0])
def test_colour_detector_finds_the_rendered_cones_with_their_colours(X):
    det = _detector()
    grid = load_map(default_map_path())              # the north corridor, white walls around
    pose = Pose2D(8.0, 13.0, 0.0)
    spec = [(0.0, 0.35, "red"), (0.0, -0.35, "yellow"), (0.3, 0.0, "blue"), (0.6, -0.12, "green"),
            (0.9, 0.2, "orange")]
    cones = [world_cone(pose, X + dx, y, c) for dx, y, c in spec]
    bgr, _ = render_rgbd(grid, cones, [], pose, CAM, np.random.default_rng(int(X * 10)))
    found = det.detect(bgr)
    for (dx, y, colour) in spec:
        want = analytic_box(X + dx, y)
        cu = (want[0] + want[2]) / 2
        hits = [d for d in found if d.bbox[0] - 1 <= cu <= d.bbox[2] + 1
                and abs(d.bbox[3] - want[3]) <= 3]
        assert hits, (X, colour, [(d.colour, d.bbox) for d in found])
        assert hits[0].colour == colour


def test_rendered_gate_goes_through_detector_and_waypoint_to_the_map():
    det = _detector()
    from perception.waypoint import compute_gates, gate_to_map
    grid = load_map(default_map_path())
    pose = Pose2D(8.0, 13.0, 0.1)
    left, right = world_cone(pose, 2.5, 0.45, "red"), world_cone(pose, 2.5, -0.45, "yellow")
    bgr, depth = render_rgbd(grid, [left, right], [], pose, CAM, np.random.default_rng(11))
    gates = compute_gates(det.detect(bgr), CAM, depth)
    assert gates and not gates[0].reversed
    obs = gate_to_map(gates[0], pose, CAM, 0.0)
    mid = ((left.x + right.x) / 2, (left.y + right.y) / 2)
    # the seed subtracts 0.1 m (OFFSET_DIST) and the depth is the cone's front: ~0.15 m short
    tx, ty = obs.target.x, obs.target.y
    assert math.hypot(tx - mid[0], ty - mid[1]) < 0.3


def test_obstacle_shapes_converts_scenario_obstacles_at_a_time():
    from mission.sim.render import obstacle_shapes
    from mission.scenario import Obstacle
    box = Obstacle(box=(1.0, 2.0, 1.5, 2.5))
    moving = Obstacle(circle=(0.0, 0.0, 0.25), path=[(2.0, 0.0)], speed=0.5)
    shapes = obstacle_shapes([box, moving], 2.0)
    assert shapes[0] == ("box", (1.0, 2.0, 1.5, 2.5))
    kind, (x, y, r) = shapes[1]
    assert kind == "circle" and r == 0.25
    assert (x, y) == pytest.approx(moving.position_at(2.0))
    assert (x, y) != (0.0, 0.0)
    # and the renderer takes them
    layers = render_layers(empty_grid(), [], shapes, Pose2D(-1.0, 2.25, 0.0), CAM, CLEAN)
    assert (layers.material == BOX).any()


@pytest.mark.parametrize("field,value", [("wash", 1.5), ("exposure", 0.0), ("depth_noise_k", -0.1),
                                         ("cone_top_radius_m", 0.2), ("min_depth_m", 20.0),
                                         ("hole_blob_px", 2.5), ("glare", float("nan"))])
def test_bad_render_params_raise_an_input_error_naming_the_field(field, value):
    with pytest.raises(InputError) as err:
        RenderParams(**{field: value})
    assert err.value.field.startswith("render.")
    assert field in err.value.one_line() or err.value.field == "render.max_depth_m"


def test_presets_differ_only_where_they_say():
    clean, bright = RenderParams.clean(), RenderParams.bright()
    assert clean.depth_noise_k == 0 and clean.glare == 0 and clean.wall_bgr == RenderParams().wall_bgr
    assert bright.wash > 0 and bright.exposure > 1 and bright.depth_noise_k == RenderParams().depth_noise_k


# --- the sensor model's random numbers ------------------------------------------------------

def test_table_normal_numbers_are_standard_normal_and_follow_the_generator():
    from mission.sim.render_sensor import _standard_normal
    a = _standard_normal(np.random.default_rng(3), (300, 300), np.empty((300, 300), np.float32))
    b = _standard_normal(np.random.default_rng(3), (300, 300), np.empty((300, 300), np.float32))
    assert np.array_equal(a, b)
    assert abs(a.mean()) < 0.01 and a.std() == pytest.approx(1.0, abs=0.01)
    assert np.mean(np.abs(a) > 1.96) == pytest.approx(0.05, abs=0.003)     # the normal's tails
    assert np.abs(a).max() < 3.7                                    # 4096 quantiles: |z| <= 3.67


@pytest.mark.parametrize("shape,blob", [((400, 400), 4), ((203, 301), 4), ((50, 64), 1)])
def test_hole_blobs_are_whole_cells_of_the_blob_grid(shape, blob):
    from mission.sim.render_sensor import _punch_holes, _random_bytes
    valid = np.ones(shape, bool)
    _punch_holes(valid, np.random.default_rng(5), 0.05, blob)
    # the reference: the same cells, upsampled block by block and cropped
    cells = _random_bytes(np.random.default_rng(5), (shape[0] // blob + 2, shape[1] // blob + 2), np.uint16)
    hole = np.kron(cells < round(0.05 * 65536), np.ones((blob, blob), bool))[:shape[0], :shape[1]]
    assert np.array_equal(valid, ~hole)
    assert np.mean(~valid) == pytest.approx(0.05, abs=0.015)
