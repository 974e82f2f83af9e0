"""Bad input and a bad environment give one line on stderr and exit 2, never a traceback."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest

from mission.cli import main
from tests.conftest import ROOT


@pytest.fixture
def read_only_dir(tmp_path) -> Path:
    """A folder nobody may write into (root ignores permissions: then a sysfs folder)."""
    if os.geteuid() != 0:
        folder = tmp_path / "ro"
        folder.mkdir()
        folder.chmod(0o555)
        yield folder
        folder.chmod(0o755)
        return
    if not os.path.isdir("/sys/kernel"):
        pytest.skip("running as root without sysfs: no read-only folder to try")
    yield Path("/sys/kernel")


def one_error_line(capsys, *words) -> str:
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "error:" in lines[0]
    for word in words:
        assert word in lines[0], lines[0]
    return lines[0]


@pytest.mark.parametrize("argv, words", [
    (["sim", "--seed", "-1"], ["--seed", ">= 0"]),
    (["sim", "--seed", "seven"], ["--seed", "integer"]),
    (["sim", "--realtime", "0"], ["--realtime", "> 0"]),
    (["sim", "--realtime", "-2"], ["--realtime", "> 0"]),
    (["sim", "--realtime", "nan"], ["--realtime", "finite"]),
    (["bench", "--seed", "-1"], ["--seed"]),
    (["bench", "--jobs", "0"], ["--jobs"]),
    (["bench", "--scenarios", "x"], ["--scenarios"]),
    (["bench", "--min-success", "1.5"], ["--min-success", "0..1"]),
    (["tree", "--at", "inf", "--run", "."], ["--at", "finite"]),
    (["tree", "--at", "3"], ["--at", "--run"]),
    (["tree", "--run", ".", "--config", "mission.yaml"], ["--config", "--run"]),
    (["robot", "--domain-id", "500"], ["--domain-id"]),
    (["robot", "--time-limit", "-1"], ["--time-limit"]),
    (["sim-ros", "--rtf", "0"], ["--rtf"]),
    (["sim-ros", "--localization", "psychic"], ["--localization"]),
    (["sim", "--localization", "gps"], ["--localization"]),
])
def test_bad_options_are_one_line_and_exit_2(argv, words, capsys):
    assert main(argv) == 2
    one_error_line(capsys, *words)


def test_tree_output_into_a_missing_or_read_only_folder(tmp_path, read_only_dir, capsys):
    assert main(["tree", "-o", str(tmp_path / "nowhere" / "tree.txt")]) == 2
    one_error_line(capsys, "tree.txt", "--output")
    assert main(["tree", "-o", str(read_only_dir / "tree.txt")]) == 2
    one_error_line(capsys, "tree.txt")
    assert main(["tree", "-o", str(tmp_path)]) == 2  # a folder
    one_error_line(capsys, "--output")
    assert main(["tree", "-o", str(tmp_path / "tree.txt")]) == 0
    assert "final goal" in (tmp_path / "tree.txt").read_text()


def test_bench_out_read_only_or_a_file(tmp_path, read_only_dir, capsys):
    assert main(["bench", "--scenarios", "1", "--out", str(read_only_dir / "runs")]) == 2
    one_error_line(capsys, "--out", "cannot write")
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert main(["bench", "--scenarios", "1", "--out", str(a_file)]) == 2
    one_error_line(capsys, "--out", "not a folder")


@pytest.mark.parametrize("encoding", ["utf-16", "binary"])
def test_config_and_scenario_files_that_are_not_utf8(tmp_path, encoding, capsys):
    text = "start: [0, 0, 0]\ngoal: [1, 1, 0]\n"
    data = text.encode("utf-16") if encoding == "utf-16" else bytes(range(256)) * 4
    for name, argv in (("mission.yaml", ["tree", "--config"]), ("path_config.txt", ["tree", "--config"]),
                       ("scenario.yaml", ["sim", "--check"])):
        path = tmp_path / name
        path.write_bytes(data)
        assert main(argv + [str(path)]) == 2
        one_error_line(capsys, name, "UTF-8")


def test_sim_out_that_is_a_file_or_read_only(tmp_path, read_only_dir, capsys):
    a_file = tmp_path / "file"
    a_file.write_text("x")
    assert main(["sim", "--out", str(a_file), "--quiet"]) == 2
    one_error_line(capsys, str(a_file), "not a folder")
    assert main(["sim", "--out", str(read_only_dir / "run"), "--quiet"]) == 2
    one_error_line(capsys, "run", "--out")


def test_detect_depth_of_another_size_is_an_error(tmp_path, capsys):
    from perception.synthetic import SceneCone, render_scene
    rgb, depth, _ = render_scene([SceneCone(2.0, 0.5, "red"), SceneCone(2.0, -0.5, "yellow")])
    img, dep = tmp_path / "frame.png", tmp_path / "small_depth.png"
    cv2.imwrite(str(img), rgb)
    cv2.imwrite(str(dep), cv2.resize(depth, (640, 480), interpolation=cv2.INTER_NEAREST))
    assert main(["detect", str(img), "--depth", str(dep)]) == 2
    line = one_error_line(capsys, "small_depth.png", "640x480", "1280x720")
    assert "depth" in line
    # pixel for pixel (the RGB image's size) is an aligned depth image too
    same = tmp_path / "same_depth.png"
    cv2.imwrite(str(same), np.full((400, 400), 1900, np.uint16))
    assert main(["detect", str(img), "--depth", str(same)]) == 0


def test_detect_batch_reports_every_bad_image_and_goes_on(tmp_path, capsys):
    from perception.synthetic import SceneCone, render_scene
    rgb, _, _ = render_scene([SceneCone(2.0, 0.5, "red")])
    good = tmp_path / "good.png"
    cv2.imwrite(str(good), rgb)
    broken = tmp_path / "broken.png"
    broken.write_bytes(b"not a png")
    missing = tmp_path / "missing.png"
    assert main(["detect", str(broken), str(good), str(missing), str(good), "--json"]) == 2
    captured = capsys.readouterr()
    objs = [json.loads(x) for x in captured.out.strip().splitlines()]
    assert [o["image"] for o in objs] == [str(broken), str(good), str(missing), str(good)]
    assert "error" in objs[0] and "error" in objs[2]
    assert objs[1]["detections"] and objs[3]["detections"]
    err = captured.err.strip().splitlines()
    assert len(err) == 2 and "broken.png" in err[0] and "missing.png" in err[1]


def test_no_traceback_through_the_real_entry_point(tmp_path):
    done = subprocess.run([sys.executable, "-m", "mission.cli", "sim", "--seed", "-1"],
                          capture_output=True, text=True, cwd=ROOT, timeout=60)
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_localization_choices_are_the_simulators():
    from mission.cli import build_parser
    from mission.sim.backend import LOCALIZERS
    for command in ("sim", "sim-ros"):
        sub = build_parser()._subparsers._group_actions[0].choices[command]
        action = next(a for a in sub._actions if a.dest == "localization")
        assert set(action.choices) == set(LOCALIZERS), command
