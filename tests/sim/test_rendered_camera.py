"""Rendered camera (``--camera rendered``): rendered RGB-D frames through the robot's perception
pipeline, on sim time: gate accuracy, the estimated pose, latency, drop-when-busy, lazy
rendering, determinism and error isolation."""
from __future__ import annotations

import math
import time

import numpy as np
import pytest

from mission.scenario import Scenario, default_scenario
from mission.sim import backend as backend_mod
from mission.sim.params import CameraSimParams, SimParams
from mission.sim.rendered_camera import RenderedCamera
from mission.sim.run import RunOptions, run_scenario
from mission.sim.world import World
from perception.camera import CameraModel
from perception.detectors import make_detector
from planning.geometry import Pose2D
from planning.rules import Cone
from tests.sim.worlds import room, run_until, scenario

GATE = [(5.0, 3.5, "red"), (5.0, 2.5, "yellow")]       # legal direction +x (red on the left)
MIDPOINT = (5.0, 3.0)


def make_camera(grid=None, seed: int = 0, **changes) -> RenderedCamera:
    p = CameraSimParams()
    for k, v in changes.items():
        setattr(p, k, v)
    return RenderedCamera(p, grid if grid is not None else room(), CameraModel(), np.random.default_rng(seed))


def gate_world(grid=None) -> World:
    return World(grid if grid is not None else room(), [Cone(*c) for c in GATE], [])


def one_frame(cam: RenderedCamera, world: World, true: Pose2D, est: Pose2D, t: float = 0.0):
    cam.frame(world, true, est, t)
    return cam.ready(t + 10.0)


# ---------------------------------------------------------------- accuracy from rendered frames

@pytest.mark.parametrize("pose", [Pose2D(1.5, 3.0, 0.0), Pose2D(2.5, 3.0, 0.0), Pose2D(3.0, 2.7, 0.15),
                                  Pose2D(2.0, 3.3, -0.2)])
def test_rendered_frames_give_the_gate_midpoint(pose):
    grid = room()
    cam = make_camera(grid, seed=1)
    obs = one_frame(cam, gate_world(grid), pose, pose)
    bgr, depth = cam.last_frame
    assert bgr.shape == (400, 400, 3) and bgr.dtype == np.uint8
    assert depth.shape == (720, 1280) and depth.dtype == np.uint16
    assert len(obs) == 1, cam.last_detections
    o = obs[0]
    assert not o.is_single_cone and not o.reversed
    assert (o.left.colour, o.right.colour) == ("red", "yellow")
    assert math.hypot(o.target.x - MIDPOINT[0], o.target.y - MIDPOINT[1]) < 0.25
    assert abs(o.direction) < 0.15        # legal direction +x in the map
    for sighting, (cx, cy, _) in ((o.left, GATE[0]), (o.right, GATE[1])):
        assert math.hypot(sighting.x - cx, sighting.y - cy) < 0.3
    assert o.stamp == 0.0


def test_gate_seen_from_its_wrong_side_is_reported_reversed():
    grid = room()
    cam = make_camera(grid, seed=2)
    pose = Pose2D(8.0, 3.0, math.pi)
    obs = one_frame(cam, gate_world(grid), pose, pose)
    assert len(obs) == 1 and obs[0].reversed
    assert math.hypot(obs[0].target.x - MIDPOINT[0], obs[0].target.y - MIDPOINT[1]) < 0.25


def test_frames_are_rendered_from_the_true_pose_and_mapped_with_the_estimated_one():
    grid = room()
    world = gate_world(grid)
    true = Pose2D(2.0, 3.0, 0.0)
    est = Pose2D(2.3, 2.6, 0.1)         # a localization error
    a = one_frame(make_camera(grid, seed=5), world, true, true)[0]
    b = one_frame(make_camera(grid, seed=5), world, true, est)[0]
    # same images (same noise) => the same gate in base_link, mapped with the estimated pose
    rel = true.inverse_transform_point(a.target.x, a.target.y)
    expected = est.transform_point(rel.x, rel.y)
    assert b.target.x == pytest.approx(expected.x, abs=1e-6)
    assert b.target.y == pytest.approx(expected.y, abs=1e-6)
    assert b.direction == pytest.approx(a.direction + 0.1, abs=1e-6)


def test_no_estimate_gives_no_observation_but_the_frame_is_processed():
    grid = room()
    cam = make_camera(grid)
    assert one_frame(cam, gate_world(grid), Pose2D(2.0, 3.0, 0.0), None) == []
    assert cam.stats.processed == 1 and len(cam.last_detections) == 2


def test_an_obstacle_in_front_hides_the_gate():
    from mission.scenario import Obstacle
    grid = room()
    world = World(grid, [Cone(*c) for c in GATE], [Obstacle(box=(3.0, 2.0, 3.3, 4.0))])
    cam = make_camera(grid)
    assert one_frame(cam, world, Pose2D(1.5, 3.0, 0.0), Pose2D(1.5, 3.0, 0.0)) == []
    assert cam.last_detections == []


# ---------------------------------------------------------------- sim-time rules

class CountingDetector:
    """The default detector, counting calls and optionally sleeping (wall time)."""

    name = "counting"

    def __init__(self, sleep_s: float = 0.0):
        self.inner = make_detector("color")
        self.calls = 0
        self.sleep_s = sleep_s

    def detect(self, bgr):
        self.calls += 1
        if self.sleep_s:
            time.sleep(self.sleep_s)
        return self.inner.detect(bgr)


def frames_at(cam, world, times, pose=Pose2D(2.0, 3.0, 0.0)):
    renders = []
    real = cam.render

    def render(w, p):
        renders.append(round(cam_time[0], 6))
        return real(w, p)
    cam.render = render
    cam_time = [0.0]
    for t in times:
        cam_time[0] = t
        cam.frame(world, pose, pose, t)
    return renders


def test_frames_arriving_while_busy_are_dropped_and_never_rendered():
    grid = room()
    world = gate_world(grid)
    cam = make_camera(grid, processing_s=0.12)
    det = CountingDetector()
    cam.pipeline.detector = det
    rendered = frames_at(cam, world, [round(0.1 * k, 6) for k in range(10)])
    assert rendered == [0.0, 0.2, 0.4, 0.6, 0.8]
    assert det.calls == 5
    assert cam.stats.frames == 10 and cam.stats.processed == 5 and cam.stats.dropped_busy == 5
    assert cam.stats.rendered == 5
    assert cam.pipeline.frames_dropped == 5 and cam.pipeline.frames_processed == 5

    cam = make_camera(grid, processing_s=0.25)
    assert frames_at(cam, world, [round(0.1 * k, 6) for k in range(10)]) == [0.0, 0.3, 0.6, 0.9]


def test_busy_time_is_sim_time_not_the_wall_clock():
    grid = room()
    world = gate_world(grid)
    cam = make_camera(grid, processing_s=0.12)
    cam.pipeline.detector = CountingDetector(sleep_s=0.15)    # slower than the modelled time
    assert frames_at(cam, world, [0.0, 0.1, 0.2]) == [0.0, 0.2]
    cam = make_camera(grid, processing_s=0.12)
    cam.pipeline.detector = CountingDetector(sleep_s=0.0)
    assert frames_at(cam, world, [0.0, 0.1, 0.2]) == [0.0, 0.2]


@pytest.mark.parametrize("latency, processing, due", [(0.3, 0.12, 0.3), (0.1, 0.25, 0.25)])
def test_observations_come_out_after_the_latency_or_the_processing(latency, processing, due):
    grid = room()
    cam = make_camera(grid, latency_s=latency, processing_s=processing)
    pose = Pose2D(2.0, 3.0, 0.0)
    cam.frame(gate_world(grid), pose, pose, 1.0)
    assert cam.ready(1.0 + due - 0.01) == []
    out = cam.ready(1.0 + due)
    assert len(out) == 1 and out[0].stamp == 1.0
    assert cam.ready(5.0) == []


def test_the_backend_delivers_rendered_observations_through_take_gate_observations():
    grid = room()
    sc = scenario(start=(2.0, 3.0, 0.0), goal=(8.0, 3.0, 0.0), cones=GATE)
    params = SimParams(camera_mode="rendered", lidar_enabled=False)
    b = backend_mod.SimBackend(sc, grid, params, seed=4)
    assert isinstance(b.camera, RenderedCamera)
    assert run_until(b, lambda b: b.time >= 1.0, 2.0)
    obs = b.take_gate_observations()
    assert obs and b.take_gate_observations() == []
    # the first frame is at 0.1 s (none at t = 0), then every 0.2 s (busy 0.12 s at 10 fps)
    assert [round(o.stamp, 6) for o in obs] == [0.1, 0.3, 0.5, 0.7]
    for o in obs:
        assert math.hypot(o.target.x - MIDPOINT[0], o.target.y - MIDPOINT[1]) < 0.25
    waypoints = [e for e in b.drain_events() if e["type"] == "waypoint"]
    assert [e["t"] for e in waypoints] == pytest.approx([0.4, 0.6, 0.8, 1.0])


def test_unknown_camera_mode_is_refused():
    with pytest.raises(ValueError, match="camera mode"):
        backend_mod.SimBackend(scenario(), room(), SimParams(camera_mode="pinhole"), seed=0)


# ---------------------------------------------------------------- whole runs (short)

def short_scenario(seed: int = 3) -> Scenario:
    """Through gate 1 of the bundled map's north corridor: 4.5 m, about 23 s of sim time."""
    return Scenario(start=Pose2D(8.0, 13.0, 0.0), goal=Pose2D(12.5, 13.0, 0.0),
                    cones=[Cone(11.0, 13.5, "red"), Cone(11.0, 12.5, "yellow")], time_limit=60.0, seed=seed)


def test_same_seed_gives_the_same_trajectory_with_the_rendered_camera(tmp_path):
    runs = []
    for name in ("a", "b"):
        summary = run_scenario(short_scenario(), RunOptions(out_dir=tmp_path / name, camera="rendered"))
        runs.append((summary, (tmp_path / name / "trajectory.csv").read_bytes()))
    (s1, t1), (s2, t2) = runs
    assert s1["success"] and s1["gates_passed"] == 1
    frames = s1["camera_frames"]
    assert s1["camera"] == "rendered" and frames["rendered"] == frames["processed"] > 50
    assert frames["dropped_busy"] > 50 and frames["observations"] > 10 and frames["errors"] == 0
    assert s1["camera_frames"] == s2["camera_frames"]
    assert t1 == t2


class FlakyDetector:
    """Raises on every other frame; otherwise the default detector."""

    name = "flaky"

    def __init__(self):
        self.inner = make_detector("color")
        self.calls = 0
        self.threads = set()

    def detect(self, bgr):
        import cv2
        self.calls += 1
        self.threads.add(cv2.getNumThreads())
        if self.calls % 2 == 0:
            raise RuntimeError("detector blew up")
        return self.inner.detect(bgr)


def test_a_frame_that_makes_the_detector_raise_is_counted_and_the_mission_goes_on(tmp_path, monkeypatch):
    made = []

    def flaky(backend, model, rng):
        cam = RenderedCamera(backend.params.camera, backend.grid, model, rng, detector=FlakyDetector())
        made.append(cam)
        return cam
    import cv2
    monkeypatch.setitem(backend_mod.CAMERAS, "rendered", flaky)
    threads_before = cv2.getNumThreads()
    summary = run_scenario(short_scenario(), RunOptions(out_dir=tmp_path / "run", camera="rendered"))
    assert cv2.getNumThreads() == threads_before          # restored after the run
    cam = made[0]
    frames = summary["camera_frames"]
    assert summary["success"] and summary["reason"] == "goal_reached"
    assert frames["errors"] > 20 and frames["processed"] > 20 and frames["observations"] > 5
    assert cam.pipeline.errors == frames["errors"] == cam.pipeline.error_reasons["RuntimeError"]
    assert frames["rendered"] == frames["processed"] + frames["errors"]
    assert cam.pipeline.detector.threads == {1}           # a rendered run keeps OpenCV on one thread


def test_a_frame_the_renderer_cannot_draw_is_counted_and_skipped():
    grid = room()
    world = gate_world(grid)
    cam = make_camera(grid)
    real = cam.render
    calls = [0]

    def render(w, p):
        calls[0] += 1
        if calls[0] == 1:
            raise ValueError("bad obstacle")
        return real(w, p)
    cam.render = render
    pose = Pose2D(2.0, 3.0, 0.0)
    cam.frame(world, pose, pose, 0.0)
    assert cam.stats.render_errors == 1 and cam.pipeline.frames_in == 0
    cam.frame(world, pose, pose, 0.1)            # not busy: the failed frame took no time
    assert cam.stats.processed == 1 and len(cam.ready(1.0)) == 1


def test_cli_camera_flag_reaches_the_run(monkeypatch, tmp_path, capsys):
    from mission import cli
    import mission.sim.run as run_mod
    seen = {}

    def fake_run(scenario, options):
        seen.update(camera=options.camera)
        return {"success": True, "reason": "goal_reached", "sim_time_s": 1.0, "wall_time_s": 0.1,
                "realtime_factor": 10.0, "cpu_time_s": 0.1, "gates_passed": 0, "cone_violations": 0,
                "collisions": 0, "kidnaps": 0, "kidnaps_recovered": 0}
    monkeypatch.setattr(run_mod, "run_scenario", fake_run)
    assert cli.main(["sim", "--camera", "rendered", "--quiet", "--out", str(tmp_path)]) == 0
    assert seen["camera"] == "rendered"
    assert cli.main(["sim", "--quiet", "--out", str(tmp_path)]) == 0
    assert seen["camera"] == "geometric"
    assert cli.main(["sim", "--camera", "pinhole"]) == 2  # a usage error: one line, exit 2
    assert "invalid choice" in capsys.readouterr().err


# ---------------------------------------------------------------- end to end (the whole default mission)

def test_END_TO_END_default_mission_with_rendered_camera(tmp_path):
    """The whole bundled mission (about 190 s of sim time; ~15 s here)."""
    summary = run_scenario(default_scenario(), RunOptions(out_dir=tmp_path / "run", camera="rendered"))
    assert summary["success"] and summary["reason"] == "goal_reached"
    assert summary["collisions"] == 0 and summary["cone_violations"] == 0
    assert summary["gates_passed"] >= 3 and summary["kidnaps_recovered"] == 1
    assert summary["camera_frames"]["errors"] == 0 and summary["camera_frames"]["observations"] > 100
