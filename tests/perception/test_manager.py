"""The pipeline manager: drop-when-busy on the injected clock, error isolation, statistics."""
import logging

import numpy as np
import pytest

from perception.camera import CameraModel
from perception.detection import Detection
from perception.manager import PerceptionManager, apply_colour
from perception.synthetic import SceneCone, render_scene
from planning.geometry import Pose2D

RGB, DEPTH, BOXES = render_scene([SceneCone(2.0, 0.5, "red"), SceneCone(2.0, -0.5, "yellow")])


class ScriptedDetector:
    """Returns fixed detections; raises on the frames listed in ``fail_on`` (by call number)."""

    name = "scripted"

    def __init__(self, dets, fail_on=()):
        self.dets, self.fail_on, self.calls = dets, set(fail_on), 0

    def detect(self, bgr):
        self.calls += 1
        if self.calls in self.fail_on:
            raise RuntimeError("detector blew up")
        return list(self.dets)


def test_pipeline_end_to_end_on_a_synthetic_frame():
    mgr = PerceptionManager()
    res = mgr.process(RGB, DEPTH, stamp=1.0, now=1.2, base_pose=Pose2D(0.0, 0.0, 0.0))
    assert res is not None
    assert sorted(d.colour for d in res.detections) == ["red", "yellow"]
    assert len(res.gates) == 1 and not res.gates[0].is_single_cone
    assert res.gates[0].target[0] == pytest.approx(1.9, abs=0.05)
    obs = res.observations[0]
    assert obs.stamp == 1.0 and obs.target.x == pytest.approx(1.9, abs=0.05)
    assert set(res.timings) == {"detect", "colour", "waypoint", "total"}
    st = mgr.stats()
    assert st["frames_in"] == 1 and st["frames_processed"] == 1 and st["frames_dropped"] == 0
    assert st["latency"]["mean_s"] == pytest.approx(0.2)


def test_frames_arriving_while_busy_are_dropped_on_the_injected_clock():
    det = ScriptedDetector([Detection(BOXES[0], "red")])
    mgr = PerceptionManager(det, processing_time_s=0.25)
    arrivals = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6]      # 10 fps
    results = [mgr.process(RGB, DEPTH, t, now=t) for t in arrivals]
    kept = [t for t, r in zip(arrivals, results) if r is not None]
    # busy for 0.25 s after each accepted frame: 0.0 (busy to 0.25), 0.3 (to 0.55), 0.6
    assert kept == [0.0, 0.3, 0.6]
    assert det.calls == 3
    assert results[0].ready_at == pytest.approx(0.25)
    assert mgr.frames_in == 7 and mgr.frames_dropped == 4 and mgr.frames_processed == 3
    assert mgr.busy(0.7) and not mgr.busy(0.85)


def test_processing_time_model_can_depend_on_the_measured_stages():
    det = ScriptedDetector([])
    mgr = PerceptionManager(det, processing_time_s=lambda t: 0.05 + 0.0 * t["total"])
    assert mgr.process(RGB, DEPTH, 0.0, 0.0).ready_at == pytest.approx(0.05)
    with pytest.raises(ValueError):
        PerceptionManager(det, processing_time_s="fast")


def test_explicit_offer_and_run_for_threaded_backends():
    det = ScriptedDetector([])
    mgr = PerceptionManager(det)
    assert mgr.offer(0.0)
    assert not mgr.offer(0.05)          # the first frame is still being processed
    assert mgr.busy(5.0)                # however late: busy until run() returns
    assert mgr.run(RGB, DEPTH, 0.0, 0.0) is not None
    assert mgr.offer(0.1)
    assert mgr.frames_dropped == 1 and mgr.frames_in == 3


@pytest.mark.parametrize("rgb,depth,reason", [
    (np.zeros((0, 400, 3), np.uint8), DEPTH, "empty"),
    (np.zeros((400, 400), np.uint8), DEPTH, "shape"),
    (np.zeros((400, 400, 3), np.float32), DEPTH, "encoding"),
    (np.zeros((300, 400, 3), np.uint8), DEPTH, "size"),
    ("not an image", DEPTH, "not an image"),
    (RGB, np.zeros((720, 1280), np.uint8), "encoding"),
    (RGB, np.zeros((400, 400), np.uint16), "shape"),
    (RGB, np.zeros((0, 0), np.uint16), "empty"),
])
def test_bad_frames_are_counted_logged_and_do_not_stop_the_pipeline(rgb, depth, reason, caplog):
    mgr = PerceptionManager(ScriptedDetector([Detection(BOXES[0], "red")]))
    with caplog.at_level(logging.WARNING, logger="perception.manager"):
        assert mgr.process(rgb, depth, 0.0, 0.0) is None
    assert mgr.errors == 1 and mgr.bad_frames == 1 and mgr.frames_processed == 0
    assert reason in caplog.text
    # the next good frame goes through
    assert mgr.process(RGB, DEPTH, 0.1, 0.1) is not None
    assert mgr.frames_processed == 1


def test_bad_stamp_is_a_bad_frame():
    mgr = PerceptionManager(ScriptedDetector([]))
    assert mgr.process(RGB, DEPTH, float("nan"), 0.0) is None
    assert mgr.bad_frames == 1


def test_exceptions_in_a_stage_are_isolated(caplog):
    det = ScriptedDetector([Detection(BOXES[0], "red")], fail_on={2, 3})
    mgr = PerceptionManager(det)
    with caplog.at_level(logging.WARNING, logger="perception.manager"):
        out = [mgr.process(RGB, DEPTH, t, t) for t in (0.0, 0.1, 0.2, 0.3)]
    assert [r is not None for r in out] == [True, False, False, True]
    assert mgr.errors == 2 and mgr.bad_frames == 0
    assert mgr.error_reasons["RuntimeError"] == 2
    assert "detector blew up" in caplog.text
    assert not mgr.busy(0.3)            # an error leaves the pipeline free


def test_depth_none_with_known_depth_detections():
    det = ScriptedDetector([Detection(BOXES[0], "red", depth_m=2.0), Detection(BOXES[1], "yellow", depth_m=2.0)])
    mgr = PerceptionManager(det)
    res = mgr.process(RGB, None, 0.0, 0.0)
    assert len(res.gates) == 1


def test_stats_and_summary():
    mgr = PerceptionManager(ScriptedDetector([]), processing_time_s=0.15)
    for t in (0.0, 0.1, 0.2):
        mgr.process(RGB, DEPTH, t - 0.05, t)
    st = mgr.stats()
    assert st["frames_dropped"] == 1 and st["frames_processed"] == 2
    assert st["stages"]["detect"]["count"] == 2
    assert st["stages"]["total"]["min_s"] <= st["stages"]["total"]["mean_s"] <= st["stages"]["total"]["max_s"]
    assert st["latency"]["mean_s"] == pytest.approx(0.05)
    assert st["modelled_processing"]["mean_s"] == pytest.approx(0.15)
    text = mgr.summary()
    assert "processed 2" in text and "dropped (busy) 1" in text and "detect" in text
    mgr.reset_stats()
    assert mgr.stats()["frames_in"] == 0


def test_colour_modes():
    dets = [Detection(BOXES[0], "unknown"), Detection(BOXES[1], "blue")]
    auto = apply_colour(RGB, dets, "auto")
    assert [d.colour for d in auto] == ["red", "blue"]           # only the unknown one is classified
    assert [d.colour for d in apply_colour(RGB, dets, "robust")] == ["red", "yellow"]
    assert [d.colour for d in apply_colour(RGB, dets, "seed")] == ["red", "yellow"]
    assert [d.colour for d in apply_colour(RGB, dets, "detector")] == ["unknown", "blue"]
    with pytest.raises(ValueError):
        apply_colour(RGB, dets, "best")
    with pytest.raises(ValueError):
        PerceptionManager(colour="best")


def test_camera_model_is_used_for_size_checks():
    mgr = PerceptionManager(ScriptedDetector([]), camera=CameraModel(width=640, height=480, cx=320, cy=240))
    assert mgr.process(RGB, DEPTH, 0.0, 0.0) is None and mgr.bad_frames == 1
    mgr2 = PerceptionManager(ScriptedDetector([]), check_rgb_size=False,
                             camera=CameraModel(width=640, height=480, cx=320, cy=240))
    assert mgr2.process(RGB, DEPTH, 0.0, 0.0) is not None


def test_process_detections_for_a_geometric_camera():
    mgr = PerceptionManager(ScriptedDetector([]), processing_time_s=0.05)
    dets = [Detection(BOXES[0], "red", depth_m=2.0), Detection(BOXES[1], "yellow", depth_m=2.0)]
    res = mgr.process_detections(dets, stamp=1.0, now=1.1, base_pose=Pose2D(5.0, 0.0, 0.0))
    assert res is not None and len(res.gates) == 1
    assert res.observations[0].target.x == pytest.approx(5.0 + 1.9, abs=0.02)
    assert res.ready_at == pytest.approx(1.15)
    assert mgr.detector.calls == 0                        # no detect stage
    assert mgr.process_detections(dets, 1.1, 1.12) is None  # busy until 1.15
    assert mgr.frames_dropped == 1
    bad = [Detection((0.0, float("nan"), 1.0, 2.0), "red", depth_m=2.0)]
    assert mgr.process_detections(bad, 1.2, 1.2) is None
    assert mgr.bad_frames == 1
    assert mgr.process_detections(["not a detection"], 1.3, 1.3) is None
    assert mgr.bad_frames == 2
    assert mgr.process_detections(dets, 1.4, 1.4) is not None
