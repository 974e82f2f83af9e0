"""Perception on ROS (mission/ros/perception.py): the own approximate-time pairing, image
decoding, and rendered OAK-D frames -> gate observations in the map frame through TF."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from tests.ros.support import require_ros

require_ros()

import rclpy  # noqa: E402
from sensor_msgs.msg import Image  # noqa: E402
from visualization_msgs.msg import MarkerArray  # noqa: E402

from mission.ros.adapter import RosRobot  # noqa: E402
from mission.ros.perception import (ApproxTimePairer, RosPerception, array_to_image,  # noqa: E402
                                    image_to_array)
from perception.camera import CameraModel  # noqa: E402
from perception.synthetic import SceneCone, render_scene  # noqa: E402
from mission.ros.messages import time_msg  # noqa: E402
from tests.ros.fakes import FakeNav2  # noqa: E402
from tests.ros.support import SpunContext, wait_until  # noqa: E402


def _pairer(slop=0.5, queue=10):
    pairs = []
    return ApproxTimePairer(slop, queue, lambda a, b: pairs.append((a, b))), pairs


def test_rgb_before_its_depth_waits_for_it_not_the_previous_depth():
    # the greedy synchronizer paired rgb1 with depth0 (0.1 s older) the moment rgb1 came
    p, pairs = _pairer()
    p.add(1, "depth0", 0.9)          # its RGB image was lost
    p.add(0, "rgb1", 1.0)
    assert pairs == []               # depth1 may still come
    p.add(1, "depth1", 1.0)
    assert pairs == [("rgb1", "depth1")]
    p.add(0, "rgb2", 1.1)
    p.add(1, "depth2", 1.1)
    assert pairs[-1] == ("rgb2", "depth2") and p.pairs == 2


def test_jittered_stamps_pair_each_with_its_nearest():
    p, pairs = _pairer()
    p.add(0, "rgb1", 1.000)
    p.add(0, "rgb2", 1.100)
    p.add(1, "depth1", 1.004)        # late: after rgb2, yet rgb1 is its partner
    assert pairs == [("rgb1", "depth1")]
    p.add(1, "depth2", 1.103)
    assert len(pairs) == 1           # an RGB image nearer 1.103 than rgb2 may still come
    p.add(0, "rgb3", 1.200)
    assert pairs == [("rgb1", "depth1"), ("rgb2", "depth2")]


def test_a_pair_waits_one_frame_when_a_nearer_partner_may_come():
    p, pairs = _pairer()
    p.add(0, "rgb1", 1.0)
    p.add(1, "depth1", 1.08)
    assert pairs == []               # an RGB image nearer 1.08 may follow
    p.add(0, "rgb2", 1.1)            # it did: rgb1 is left without a partner
    assert pairs == []               # and a depth image nearer 1.1 than 1.08 may follow
    p.add(1, "depth2", 1.18)         # it did not
    assert pairs == [("rgb2", "depth1")]


def test_a_lost_image_leaves_its_partner_unpaired():
    p, pairs = _pairer()
    p.add(0, "rgb1", 1.0)
    p.add(0, "rgb2", 1.1)
    p.add(1, "depth2", 1.1)          # depth1 was lost
    assert pairs == [("rgb2", "depth2")]
    assert p._queues == ([], [])


def test_nothing_pairs_beyond_the_slop():
    p, pairs = _pairer(slop=0.5)
    p.add(0, "rgb1", 1.0)
    p.add(1, "depth_far", 2.0)       # 1.0 s away: rgb1 can never be paired
    assert pairs == [] and [t for t, _ in p._queues[0]] == []
    p.add(0, "rgb2", 2.0)
    assert pairs == [("rgb2", "depth_far")]
    p, pairs = _pairer(slop=0.05)
    p.add(0, "rgb1", 1.0)
    p.add(0, "rgb2", 1.2)
    p.add(1, "depth1", 1.1)          # nearest rgb1 / rgb2 are 0.1 s away: no pair, both dropped
    p.add(1, "depth2", 1.3)
    assert pairs == []


def test_the_default_slop_pairs_equal_stamps_not_images_a_frame_apart():
    import yaml

    from mission.ros.perception import DEFAULT_PERCEPTION_PARAMETERS
    slop = DEFAULT_PERCEPTION_PARAMETERS["perception.sync_slop_s"]
    root = Path(__file__).resolve().parents[2]
    shipped = yaml.safe_load((root / "ros/params/mission.yaml").read_text())
    assert shipped["/**/cone_mission"]["ros__parameters"]["perception"]["sync_slop_s"] == slop
    p, pairs = _pairer(slop=slop)
    p.add(0, "rgb1", 1.0)
    p.add(1, "depth1", 1.0)
    p.add(0, "rgb2", 1.1)            # depth2 was lost
    p.add(1, "depth3", 1.2)          # rgb3 was lost: rgb2 and depth3 are a frame (0.1 s) apart
    p.add(0, "rgb4", 1.3)
    p.add(1, "depth4", 1.3)
    assert pairs == [("rgb1", "depth1"), ("rgb4", "depth4")]


def test_stamps_out_of_order_within_a_stream_are_sorted():
    p, pairs = _pairer()
    p.add(0, "rgb2", 2.0)
    p.add(0, "rgb1", 1.0)
    p.add(1, "depth1", 1.0)
    p.add(1, "depth2", 2.0)
    assert pairs == [("rgb1", "depth1"), ("rgb2", "depth2")]


def test_pairer_queue_is_bounded():
    p = ApproxTimePairer(0.01, 3, lambda a, b: None)
    for i in range(10):
        p.add(0, i, float(i))
    assert len(p._queues[0]) == 3
    assert [t for t, _ in p._queues[0]] == [7.0, 8.0, 9.0]


def test_image_round_trip_and_bad_encoding():
    bgr = np.random.default_rng(1).integers(0, 255, (4, 5, 3), dtype=np.uint8)
    assert np.array_equal(image_to_array(array_to_image(bgr, "bgr8")), bgr)
    rgb_msg = array_to_image(bgr[:, :, ::-1].copy(), "rgb8")
    assert np.array_equal(image_to_array(rgb_msg), bgr)
    depth = np.arange(12, dtype=np.uint16).reshape(3, 4) * 100
    assert np.array_equal(image_to_array(array_to_image(depth, "16UC1")), depth)
    bad = array_to_image(depth, "yuv422")
    with pytest.raises(ValueError):
        image_to_array(bad)


def test_rendered_gate_becomes_a_map_observation(tmp_path):
    fake_ctx = SpunContext()
    fake = FakeNav2(fake_ctx.context)
    rgb_pub = fake.node.create_publisher(Image, "/oakd/rgb/preview/image_raw", 10)
    depth_pub = fake.node.create_publisher(Image, "/oakd/stereo/image_raw", 10)
    markers = []
    fake.node.create_subscription(MarkerArray, "cone_mission/gates", lambda m: markers.append(m), 10)
    fake_ctx.add(fake.node)
    fake_ctx.start()
    ctx = SpunContext()
    node = rclpy.create_node("cone_mission", context=ctx.context)
    robot = RosRobot(node=node)
    perception = RosPerception(robot, parameters={"perception.publish_annotated": False})
    ctx.add(node)
    ctx.start()
    try:
        # camera frame 1 m ahead of the map origin, yawed 90 deg (looking along map +y)
        fake.publish_tf("map", "oakd_rgb_camera_frame", 0.0, 1.0, 0.0, math.pi / 2, static=True)
        assert wait_until(lambda: robot.lookup_transform("map", "oakd_rgb_camera_frame") is not None)
        cam = CameraModel()
        rgb, depth, boxes = render_scene([SceneCone(2.5, 0.5, "red"), SceneCone(2.5, -0.5, "yellow"),
                                          SceneCone(2.5, 1.4, "green")], cam)
        got, green = [], []

        def publish_and_check():
            t = 10.0
            h = Image().header
            h.stamp = time_msg(t)
            h.frame_id = "oakd_rgb_camera_frame"
            rgb_pub.publish(array_to_image(rgb, "bgr8", h))
            depth_pub.publish(array_to_image(depth, "16UC1", h))
            got.extend(robot.take_gate_observations())
            green.extend(robot.take_cone_observations())
            return bool(got) and bool(green)

        assert wait_until(publish_and_check, 15.0, period=0.2)
        obs = got[0]
        # camera-frame gate at x = 2.5 - 0.1 (seed depth offset) straight ahead -> map (1, ~2.4)
        assert obs.target.x == pytest.approx(1.0, abs=0.1)
        assert obs.target.y == pytest.approx(2.4, abs=0.2)
        assert obs.direction == pytest.approx(math.pi / 2, abs=0.2)
        assert obs.left.colour == "red" and obs.right.colour == "yellow"
        assert not obs.reversed and obs.stamp == pytest.approx(10.0)
        assert obs.left.x < obs.right.x  # looking along +y, the left (red) cone is at smaller x
        # the green cone: an obstacle sighting (no gate) 2.4 m ahead, 1.34 m to the camera's left
        cone = green[0].cone
        assert cone.colour == "green" and not cone.virtual
        assert cone.x == pytest.approx(1.0 - 1.34, abs=0.15) and cone.y == pytest.approx(2.4, abs=0.2)
        assert wait_until(lambda: bool(markers))
        assert perception.manager.frames_processed >= 1
    finally:
        robot.close()
        fake.stop()
        ctx.close()
        fake_ctx.close()


def test_mission_params_name_only_perception_parameters():
    import dataclasses
    from pathlib import Path

    from mission.commands.robot import node_parameters
    from mission.ros.perception import DEFAULT_PERCEPTION_PARAMETERS
    from perception.waypoint import WaypointParams

    root = Path(__file__).resolve().parents[2]
    params = node_parameters(str(root / "ros/params/mission.yaml"))
    known = set(DEFAULT_PERCEPTION_PARAMETERS) | {
        f"perception.waypoint.{f.name}" for f in dataclasses.fields(WaypointParams)}
    perception_keys = {k for k in params if k.startswith("perception.")}
    assert perception_keys and perception_keys - known == set()
