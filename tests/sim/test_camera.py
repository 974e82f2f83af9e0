"""Geometric camera: visibility, occlusion, projected boxes, latency and drop-when-busy."""
from __future__ import annotations

import math

import numpy as np
import pytest

from mission.scenario import Obstacle
from mission.sim.camera import GeometricCamera
from mission.sim.params import CameraSimParams
from mission.sim.world import World
from perception.camera import CameraModel
from planning.geometry import Pose2D
from planning.rules import Cone
from tests.sim.worlds import backend, quiet_params, room, scenario


def exact_camera(**changes) -> GeometricCamera:
    p = CameraSimParams(box_noise_px=0.0, dropout=0.0, depth_sigma_m=0.0, depth_sigma_per_m2=0.0)
    for k, v in changes.items():
        setattr(p, k, v)
    return GeometricCamera(p, CameraModel(), np.random.default_rng(0))


def world_with(cones, obstacles=(), walls=()):
    return World(room(10.0, 6.0, walls=walls), [Cone(*c) for c in cones], list(obstacles))


def test_cone_ahead_is_detected_with_its_projected_box():
    cam = exact_camera()
    world = world_with([(4.0, 3.0, "red")])
    dets = cam.detect(world, Pose2D(1.0, 3.0, 0.0))
    assert len(dets) == 1
    d = dets[0]
    m = CameraModel()
    X = 3.0
    # width: the base circle's silhouette, centred on the image centre column
    assert (d.bbox[0] + d.bbox[2]) / 2 == pytest.approx(m.cx, abs=1e-6)
    assert d.bbox[2] - d.bbox[0] == pytest.approx(2 * m.fx * 0.075 / math.sqrt(X * X - 0.075 ** 2), rel=0.02)
    # bottom: nearest base point on the floor; top: the apex
    assert d.bbox[3] == pytest.approx(m.cy + m.fy * 0.244 / (X - 0.075), rel=1e-6)
    assert d.bbox[1] == pytest.approx(m.cy - m.fy * (0.18 - 0.244) / X, rel=1e-6)
    assert d.colour == "red"
    assert d.depth_m == pytest.approx(X - 0.0375, abs=1e-6)


def test_field_of_view_and_range_limits():
    cam = exact_camera()
    world = world_with([(2.0, 5.5, "yellow"),   # far to the left: outside the ~64 deg FOV
                        (9.5, 3.0, "yellow"),   # 8.5 m: beyond max range
                        (1.4, 3.0, "yellow"),   # 0.4 m: its foot is below the image
                        (0.5, 3.0, "yellow")])  # behind
    assert cam.detect(world, Pose2D(1.0, 3.0, 0.0)) == []
    # the far one is seen once the robot is within 8 m
    assert len(cam.detect(world, Pose2D(2.0, 3.0, 0.0))) == 1


def test_wall_between_camera_and_cone_hides_it():
    cam = exact_camera()
    world = world_with([(5.0, 3.0, "blue")], walls=[(3.0, 2.0, 3.1, 4.0)])
    assert cam.detect(world, Pose2D(1.0, 3.0, 0.0)) == []
    assert len(cam.detect(world, Pose2D(3.5, 3.0, 0.0))) == 1


def test_obstacle_between_camera_and_cone_hides_it():
    cam = exact_camera()
    cones = [(5.0, 3.0, "blue")]
    world = world_with(cones, obstacles=[Obstacle(circle=(3.0, 3.0, 0.3))])
    assert cam.detect(world, Pose2D(1.0, 3.0, 0.0)) == []
    world = world_with(cones, obstacles=[Obstacle(box=(2.9, 2.5, 3.1, 3.5))])
    assert cam.detect(world, Pose2D(1.0, 3.0, 0.0)) == []
    world = world_with(cones, obstacles=[Obstacle(circle=(3.0, 4.5, 0.3))])
    assert len(cam.detect(world, Pose2D(1.0, 3.0, 0.0))) == 1


def test_cone_against_a_wall_is_still_visible():
    cam = exact_camera()
    world = world_with([(5.0, 5.85, "red")])   # its base touches the top wall's cells
    assert len(cam.detect(world, Pose2D(1.5, 5.4, 0.0))) == 1


def test_dropout_and_noise_come_from_the_generator():
    p = CameraSimParams(dropout=0.5, box_noise_px=2.0)
    world = world_with([(4.0, 3.0, "red")])
    a = GeometricCamera(p, CameraModel(), np.random.default_rng(5))
    b = GeometricCamera(p, CameraModel(), np.random.default_rng(5))
    runs_a = [a.detect(world, Pose2D(1.0, 3.0, 0.0)) for _ in range(200)]
    runs_b = [b.detect(world, Pose2D(1.0, 3.0, 0.0)) for _ in range(200)]
    assert runs_a == runs_b
    seen = sum(1 for r in runs_a if r)
    assert 70 < seen < 130
    widths = [r[0].bbox[2] - r[0].bbox[0] for r in runs_a if r]
    assert np.std(widths) > 1.0


def test_gate_observation_through_the_perception_code_after_the_latency():
    sc = scenario(cones=[(4.0, 3.5, "red"), (4.0, 2.5, "yellow")])
    params = quiet_params(camera_enabled=True)
    b = backend(sc=sc, params=params)
    obs, first_t = [], None
    while b.time < 1.0:
        b.step()
        got = b.take_gate_observations()
        if got and first_t is None:
            first_t = b.time
        obs += got
    assert first_t == pytest.approx(0.1 + 0.3, abs=1e-9)   # first frame at t = 0.1 s + 0.3 s latency
    assert obs and all(o.stamp <= b.time - 0.3 + 1e-9 for o in obs)
    o = obs[0]
    assert not o.reversed and not o.is_single_cone
    assert o.left.colour == "red" and o.right.colour == "yellow"
    # the seed's geometry: target near the gate midpoint (the depth offset pulls it closer)
    assert o.target.distance_to(Pose2D(4.0, 3.0)) < 0.25
    assert abs(o.direction) < 0.1
    # frames at 10 Hz, every other one dropped while the pipeline is busy (0.12 s)
    st = b.camera.stats
    assert st.frames == 10 and st.processed == 5 and st.dropped_busy == 5
    ev = [e for e in b.drain_events() if e["type"] == "waypoint"]
    assert len(ev) == len(obs)


def test_gate_seen_from_its_exit_side_is_reversed():
    sc = scenario(start=(7.0, 3.0, math.pi), cones=[(4.0, 3.5, "red"), (4.0, 2.5, "yellow")])
    b = backend(sc=sc, params=quiet_params(camera_enabled=True))
    obs = []
    while b.time < 1.0:
        b.step()
        obs += b.take_gate_observations()
    assert obs and all(o.reversed for o in obs)
    assert all(abs(o.direction) < 0.2 for o in obs)   # the legal direction stays +x


def test_observations_use_the_estimated_pose():
    # a silent kidnap moves the robot; the estimate stays behind, and so do the observations
    from mission.scenario import Kidnap
    sc = scenario(start=(1.0, 1.0, 0.0), cones=[(4.0, 3.5, "red"), (4.0, 2.5, "yellow")],
                  kidnaps=[Kidnap(at=0.0, to=Pose2D(1.0, 3.0, 0.0), sensed=False)])
    b = backend(sc=sc, params=quiet_params(camera_enabled=True))
    obs = []
    while b.time < 1.0:
        b.step()
        obs += b.take_gate_observations()
    assert obs
    # seen from (1, 3) but placed as if the camera were at (1, 1): 2 m too low
    assert obs[0].target.distance_to(Pose2D(4.0, 1.0)) < 0.25
