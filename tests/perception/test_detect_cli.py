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
