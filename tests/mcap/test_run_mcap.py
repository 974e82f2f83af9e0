"""A simulated run's run.mcap read back with the mcap ROS 2 decoder (issue 15's Done-when)."""
from __future__ import annotations

import csv
import json
import math

import numpy as np
import pytest
import yaml

from mission.mcap import schemas
from mission.mcap import topics as T
from mission.mcap.sim_record import CONE_RGB
from mission.scenario import default_scenario
from mission.sim.run import RunOptions, run_scenario

SIM_S = 12.0  # the default mission sees its first gate tracks at about 8.5 s


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    scenario = default_scenario()
    summary = run_scenario(scenario, RunOptions(out_dir=out, stop_when=lambda b: b.time >= SIM_S - 1e-9))
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(out / "run.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary_rec = reader.get_summary()
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        messages = [(ch.topic, sch.name, m.log_time, msg) for sch, ch, m, msg in reader.iter_decoded_messages(log_time_order=False)]
    return {"out": out, "summary": summary, "scenario": scenario, "messages": messages,
            "mcap_summary": summary_rec, "metadata": metadata}


def by_topic(run, topic):
    return [(t, msg) for name, _, t, msg in run["messages"] if name == topic]


def test_every_topic_present_with_its_type(run):
    seen = {name: typ for name, typ, _, _ in run["messages"]}
    expected = {t.name: t.type for t in T.ALL if t not in T.CAMERA_TOPICS}
    assert seen == expected


def test_channels_carry_rosbag2_metadata(run):
    s = run["mcap_summary"]
    assert s.statistics is not None and s.statistics.message_count == len(run["messages"])
    for ch in s.channels.values():
        topic = T.by_name(ch.topic)
        assert ch.message_encoding == "cdr"
        sch = s.schemas[ch.schema_id]
        assert (sch.name, sch.encoding) == (topic.type, "ros2msg")
        assert sch.data.decode() == schemas.schema_text(topic.type)
        profile = yaml.safe_load(ch.metadata["offered_qos_profiles"])[0]
        assert profile["durability"] == topic.qos.durability and profile["reliability"] == topic.qos.reliability
        assert ch.metadata["topic_type_hash"] == schemas.type_hash(topic.type)
    assert run["metadata"]["rosbag2"] == {"ROS_DISTRO": "jazzy"}


def test_log_times_are_sim_time_and_never_go_back(run):
    times = [t for _, _, t, _ in run["messages"]]
    assert times == sorted(times)
    for t, msg in by_topic(run, "/clock"):
        assert t == msg.clock.sec * 10**9 + msg.clock.nanosec
    assert max(times) == round(run["summary"]["sim_time_s"] * 1e9)
    for t, msg in by_topic(run, "/odom"):
        assert t == msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec


def test_message_counts_match_the_run(run):
    sim_s = run["summary"]["sim_time_s"]
    steps = round(sim_s / 0.05)
    assert len(by_topic(run, "/clock")) == steps + 1  # the start and every step
    assert len(by_topic(run, "/tf")) == len(by_topic(run, "/odom")) == steps + 1
    scans = by_topic(run, "/scan")
    assert len(scans) == math.floor(sim_s * 5 + 1e-9) + 1  # 5 Hz from t = 0
    assert np.allclose(np.diff([t for t, _ in scans]) / 1e9, 0.2)
    assert len(by_topic(run, "/amcl_pose")) == len(scans)
    assert len(by_topic(run, "/cone_mission/tree")) == run["summary"]["ticks"]
    events = [json.loads(l) for l in (run["out"] / "events.jsonl").read_text().splitlines()]
    recorded = [json.loads(m.data) for _, m in by_topic(run, "/cone_mission/events")]
    # the same records (events.jsonl is sorted by time at the end; the MCAP has them as they
    # happened, each logged no earlier than the message before it)
    key = lambda e: json.dumps(e, sort_keys=True)  # noqa: E731
    assert sorted(map(key, recorded)) == sorted(map(key, events))
    assert len(by_topic(run, "/map")) == len(by_topic(run, "/tf_static")) == 1


def test_tf_tree_is_complete_and_truth_is_the_trajectory(run):
    parents = {}
    for _, msg in by_topic(run, "/tf") + by_topic(run, "/tf_static"):
        for tf in msg.transforms:
            parents[tf.child_frame_id] = tf.header.frame_id
    assert parents == {"odom": "map", "base_link": "odom", "truth": "map", "rplidar_link": "base_link",
                       "oakd_rgb_camera_frame": "base_link",
                       "oakd_rgb_camera_optical_frame": "oakd_rgb_camera_frame"}
    frames_used = {m.header.frame_id for name, _, _, m in run["messages"] if hasattr(m, "header")}
    assert frames_used <= set(parents) | {"map"}
    with open(run["out"] / "trajectory.csv") as f:
        rows = [tuple(map(float, r)) for r in list(csv.reader(f))[1:]]
    truth = [(t / 1e9, tf.transform.translation.x, tf.transform.translation.y,
              2 * math.atan2(tf.transform.rotation.z, tf.transform.rotation.w))
             for t, m in by_topic(run, "/tf") for tf in m.transforms if tf.child_frame_id == "truth"]
    assert len(truth) == len(rows)
    assert np.allclose(np.array(truth)[:, :3], np.array(rows)[:, :3], atol=1e-4)


def test_map_and_scan_decode_to_the_run(run):
    from mission.sim.run import load_grid

    grid = load_grid(run["scenario"])
    (_, m), = by_topic(run, "/map")
    assert (m.info.width, m.info.height) == (grid.width, grid.height)
    assert m.info.resolution == pytest.approx(grid.resolution)
    cells = np.array(m.data, dtype=np.int8).reshape(m.info.height, m.info.width)
    assert np.array_equal(cells == 100, grid.occupied)
    _, scan = by_topic(run, "/scan")[0]
    assert scan.header.frame_id == "rplidar_link" and len(scan.ranges) == 360
    _, est = by_topic(run, "/amcl_pose")[-1]
    cov = np.array(est.pose.covariance).reshape(6, 6)
    assert np.all(np.diag(cov)[[0, 1, 5]] > 0) and np.allclose(cov, cov.T)


def test_marker_colours(run):
    (_, cones), = by_topic(run, "/cone_mission/sim/cones")
    cone_markers = [m for m in cones.markers if m.ns == "cones"]
    assert len(cone_markers) == len(run["scenario"].cones)
    for m, c in zip(cone_markers, run["scenario"].cones):
        assert (m.pose.position.x, m.pose.position.y) == pytest.approx((c.x, c.y))
        assert (m.color.r, m.color.g, m.color.b) == pytest.approx(CONE_RGB[c.colour], abs=1e-6)
    moving = by_topic(run, "/cone_mission/sim/obstacles")
    assert moving and all(len(m.markers) == sum(o.moving for o in run["scenario"].obstacles) for _, m in moving)
    tracks = by_topic(run, "/cone_mission/gate_tracks")
    assert tracks, "the default mission tracks a gate within the first 12 s"
    gates = [g for _, m in tracks for g in m.markers if g.ns == "gate" and g.action == 0]
    assert {g.type for g in gates} <= {3, 4}  # passed = filled cylinder, else a ring
    for g in gates:
        assert g.color.g > 0.5 or g.color.r == pytest.approx(0.6)  # green (confirmed/passed) or grey


def test_no_mcap_writes_none(tmp_path):
    run_scenario(default_scenario(), RunOptions(out_dir=tmp_path, mcap=False, stop_when=lambda b: b.time >= 1.0))
    assert (tmp_path / "trajectory.csv").is_file() and not (tmp_path / "run.mcap").exists()


def read(path, topics=None):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        return [(ch.topic, m.log_time, msg) for _, ch, m, msg in reader.iter_decoded_messages(topics=topics)]


@pytest.mark.parametrize("image_hz", [1.0, None])
def test_rendered_camera_images_decimated_by_default(tmp_path, image_hz):
    run_scenario(default_scenario(), RunOptions(out_dir=tmp_path, camera="rendered", mcap_image_hz=image_hz,
                                                stop_when=lambda b: b.time >= 2.5 - 1e-9))
    msgs = read(tmp_path / "run.mcap", [t.name for t in T.CAMERA_TOPICS])
    rgb = [m for topic, _, m in msgs if topic == T.RGB.name]
    depth = [m for topic, _, m in msgs if topic == T.DEPTH.name]
    info = [m for topic, _, m in msgs if topic == T.RGB_INFO.name]
    assert len(rgb) == len(depth) == len(info) > 0
    if image_hz is None:  # every rendered frame (at 10 fps the busy pipeline takes every other)
        assert len(rgb) >= 10
    else:
        assert len(rgb) == 3  # 1 Hz over 2.5 s
        times = [t for topic, t, _ in msgs if topic == T.RGB.name]
        assert np.all(np.diff(times) >= 1e9 - 1)
    img, d, k = rgb[0], depth[0], info[0]
    assert (img.height, img.width, img.encoding, img.step) == (400, 400, "bgr8", 1200)
    assert (d.height, d.width, d.encoding) == (720, 1280, "16UC1")
    assert img.header.frame_id == d.header.frame_id == k.header.frame_id == T.OPTICAL_FRAME
    stamps = {(m.header.stamp.sec, m.header.stamp.nanosec) for m in (img, d, k)}
    assert len(stamps) == 1
    assert k.k[0] == pytest.approx(322.03) and k.k[4] == pytest.approx(429.4)
    px = np.frombuffer(bytes(img.data), np.uint8).reshape(400, 400, 3)
    assert px.std() > 0  # a picture, not a blank frame


def test_an_interrupted_run_leaves_a_readable_file(tmp_path):
    def interrupt(backend):
        if backend.time >= 2.0:
            raise KeyboardInterrupt
        return False

    with pytest.raises(KeyboardInterrupt):
        run_scenario(default_scenario(), RunOptions(out_dir=tmp_path, stop_when=interrupt))
    msgs = read(tmp_path / "run.mcap", ["/clock"])
    assert msgs and msgs[-1][1] == 2_000_000_000  # up to the step that was interrupted


def test_map_odom_base_link_is_the_estimate(run):
    tf_at = {t: m for t, m in by_topic(run, "/tf")}
    checked = 0
    for t, est in by_topic(run, "/amcl_pose"):
        tfs = {tf.child_frame_id: tf.transform for tf in tf_at[t].transforms}
        mo, ob = tfs["odom"], tfs["base_link"]
        yaw = lambda q: 2 * math.atan2(q.z, q.w)  # noqa: E731
        a = yaw(mo.rotation)
        x = mo.translation.x + math.cos(a) * ob.translation.x - math.sin(a) * ob.translation.y
        y = mo.translation.y + math.sin(a) * ob.translation.x + math.cos(a) * ob.translation.y
        p = est.pose.pose
        assert (x, y) == pytest.approx((p.position.x, p.position.y), abs=1e-9)
        d = (a + yaw(ob.rotation)) - yaw(p.orientation)
        assert math.isclose(math.remainder(d, 2 * math.pi), 0.0, abs_tol=1e-9)
        checked += 1
    assert checked == len(by_topic(run, "/scan"))


def test_tree_text_is_the_runners_at_every_tick(tmp_path):
    """The cached tree text equals what the runner draws, tick by tick."""
    from mission.mcap.sim_record import SimRecording

    drawn = []
    real = SimRecording.tick

    def tick(self, t, runner):
        real(self, t, runner)
        drawn.append(runner.tree_text())

    import unittest.mock as mock
    with mock.patch.object(SimRecording, "tick", tick):
        run_scenario(default_scenario(), RunOptions(out_dir=tmp_path, stop_when=lambda b: b.time >= 6.0))
    recorded = [m.data for _, _, m in read(tmp_path / "run.mcap", ["/cone_mission/tree"])]
    assert recorded == drawn and len(set(recorded)) > 1
