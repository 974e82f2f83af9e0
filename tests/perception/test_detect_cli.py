"""``cone-mission detect``: JSON per image, waypoint with --depth, overlays, exit 2 on bad input."""
import json

import cv2
import numpy as np
import pytest

from mission.cli import main
from perception.synthetic import SceneCone, render_scene


@pytest.fixture()
def frame(tmp_path):
    rgb, depth, boxes = render_scene([SceneCone(2.0, 0.5, "red"), SceneCone(2.0, -0.5, "yellow")])
    img, dep = tmp_path / "frame.png", tmp_path / "frame_depth.png"
    cv2.imwrite(str(img), rgb)
    cv2.imwrite(str(dep), depth)
    return img, dep, boxes


def test_json_detections(frame, capsys):
    img, _, boxes = frame
    assert main(["detect", str(img), str(img), "--json"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 2
    obj = json.loads(lines[0])
    assert obj["image"] == str(img)
    assert "gates" not in obj
    assert sorted(d["color"] for d in obj["detections"]) == ["red", "yellow"]
    for d in obj["detections"]:
        assert set(d) == {"bbox", "color", "score"} and len(d["bbox"]) == 4 and 0 < d["score"] <= 1


def test_json_waypoint_with_depth_and_overlay(frame, tmp_path, capsys):
    img, dep, _ = frame
    out = tmp_path / "out"
    assert main(["detect", str(img), "--depth", str(dep), "--json", "--out", str(out)]) == 0
    obj = json.loads(capsys.readouterr().out)
    wp = obj["waypoint"]
    assert wp == obj["gates"][0]
    assert wp["target"][0] == pytest.approx(1.9, abs=0.05) and wp["target"][1] == pytest.approx(0.0, abs=0.05)
    assert wp["reversed"] is False and wp["direction_deg"] == pytest.approx(0.0, abs=1.0)
    assert wp["left"]["color"] == "red" and wp["right"]["color"] == "yellow"
    overlay = cv2.imread(str(out / "frame_overlay.png"))
    assert overlay is not None and overlay.shape == (400, 400, 3)


def test_text_output(frame, capsys):
    img, dep, _ = frame
    assert main(["detect", str(img), "--depth", str(dep)]) == 0
    text = capsys.readouterr().out
    assert "2 cone(s)" in text and "waypoint" in text and "red" in text


def test_bad_image_exits_2_with_one_line(tmp_path, capsys):
    bad = tmp_path / "broken.png"
    bad.write_bytes(b"not a png")
    assert main(["detect", str(bad), "--json"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "broken.png" in err and "image" in err
    assert main(["detect", str(tmp_path / "missing.png")]) == 2
    assert "missing.png" in capsys.readouterr().err


def test_bad_depth_and_arguments_exit_2(frame, tmp_path, capsys):
    img, dep, _ = frame
    eight_bit = tmp_path / "depth8.png"
    cv2.imwrite(str(eight_bit), np.zeros((720, 1280), np.uint8))
    assert main(["detect", str(img), "--depth", str(eight_bit)]) == 2
    assert "depth8.png" in capsys.readouterr().err
    assert main(["detect", str(img), str(img), "--depth", str(dep)]) == 2          # one depth for two images
    assert "--depth" in capsys.readouterr().err
    assert main(["detect", str(img), "--detector", "yolo"]) == 2
    assert "detector" in capsys.readouterr().err


def test_the_shipped_sample_pair_shows_the_first_gate(capsys, tmp_path):
    """mission/data/samples (scripts/make_detect_sample.py): the README's detect example."""
    from pathlib import Path

    samples = Path(__file__).resolve().parents[2] / "mission" / "data" / "samples"
    assert main(["detect", str(samples / "gate_rgb.png"), "--depth", str(samples / "gate_depth.png"),
                 "--json"]) == 0
    obj = json.loads(capsys.readouterr().out)
    colours = [d["color"] for d in obj["detections"]]
    assert colours.count("red") >= 1 and colours.count("yellow") >= 1
    wp = obj["waypoint"]
    assert wp is not None and 1.4 < float(np.hypot(*wp["target"][:2])) < 2.0  # the gate is 1.8 m ahead
    # the sample is what the script renders today (up to library rounding: the oldest OpenCV may
    # anti-alias an edge differently)
    import subprocess
    import sys
    subprocess.run([sys.executable, str(samples.parents[2] / "scripts" / "make_detect_sample.py"), str(tmp_path)],
                   check=True, capture_output=True, timeout=120)
    for name in ("gate_rgb.png", "gate_depth.png"):
        a = cv2.imread(str(samples / name), cv2.IMREAD_UNCHANGED)
        b = cv2.imread(str(tmp_path / name), cv2.IMREAD_UNCHANGED)
        assert a.shape == b.shape, name
        assert np.mean(np.abs(a.astype(float) - b.astype(float)) > 2) < 0.01, name
