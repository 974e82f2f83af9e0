"""`cone-mission tree`: text and dot renderings, Graphviz handling, one-line errors with exit 2."""
from __future__ import annotations

import os
import shutil
import subprocess
import sys

import pytest

from tests.conftest import ROOT

BRANCHES = ["kidnap guard", "relocalize", "follow waypoint", "view around", "final goal"]


def cli(*args, env=None):
    return subprocess.run([sys.executable, "-m", "mission.cli", *args], capture_output=True, text=True,
                          cwd=ROOT, env=env, timeout=60)


def test_unicode_shows_the_five_branches_in_priority_order():
    done = cli("tree", "--format", "unicode")
    assert done.returncode == 0, done.stderr
    positions = [done.stdout.index(name) for name in BRANCHES]
    assert positions == sorted(positions)
    assert "gather" in done.stdout.split("priorities")[0], "data gathering comes first"


def test_dot_is_accepted_by_graphviz(tmp_path):
    done = cli("tree", "--format", "dot")
    assert done.returncode == 0, done.stderr
    assert done.stdout.lstrip().startswith("digraph")
    dot = shutil.which("dot")
    if dot is None:
        pytest.skip("Graphviz 'dot' not installed")
    rendered = subprocess.run([dot, "-Tsvg"], input=done.stdout, capture_output=True, text=True, timeout=60)
    assert rendered.returncode == 0, rendered.stderr
    assert "<svg" in rendered.stdout


def test_svg_to_file_with_graphviz(tmp_path):
    if shutil.which("dot") is None:
        pytest.skip("Graphviz 'dot' not installed")
    out = tmp_path / "tree.svg"
    done = cli("tree", "--format", "svg", "-o", str(out))
    assert done.returncode == 0, done.stderr
    assert "<svg" in out.read_text()


def test_svg_without_graphviz_is_one_line_and_exit_2(tmp_path):
    env = dict(os.environ, PATH=str(tmp_path))  # no dot on this PATH
    done = subprocess.run([sys.executable, "-m", "mission.cli", "tree", "--format", "png"], capture_output=True,
                          text=True, cwd=ROOT, env=env, timeout=60)
    assert done.returncode == 2
    assert len(done.stderr.strip().splitlines()) == 1
    assert "Graphviz" in done.stderr and "Traceback" not in done.stderr


def test_bad_config_is_one_line_naming_file_and_line(tmp_path):
    bad = tmp_path / "path_config.txt"
    bad.write_text("1, 2, TurtleBot4Directions.NORTH\n3, 4, TurtleBot4Directions.UPWARDS\n")
    done = cli("tree", "--config", str(bad))
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in done.stderr
    assert f"{bad}:2:" in lines[0] and "UPWARDS" in lines[0]


def test_help_on_each_subcommand():
    done = cli("--help")
    assert done.returncode == 0
    assert cli("tree", "--help").returncode == 0


def test_tree_state_from_a_run_folder(tmp_path):
    from behaviours.robot import GoalStatus
    from tests.support import Harness

    h = Harness()
    lines = []
    for _ in range(3):
        h.tick()
        lines.append(h.runner.tick_record())
    h.robot.finish_active(GoalStatus.SUCCEEDED)
    h.tick()
    lines.append(h.runner.tick_record())
    import json
    (tmp_path / "ticks.jsonl").write_text("".join(json.dumps(r) + "\n" for r in lines))
    done = cli("tree", "--run", str(tmp_path), "--at", "0.15", "--format", "unicode")
    assert done.returncode == 0, done.stderr
    assert "tick 2 at t = 0.1 s" in done.stderr
    assert "navigate to final goal [*]" in done.stdout  # RUNNING at that time
    end = cli("tree", "--run", str(tmp_path), "--format", "dot")
    assert end.returncode == 0
    assert 'xlabel=success' in end.stdout
    bad = cli("tree", "--run", str(tmp_path / "missing"))
    assert bad.returncode == 2 and "no ticks.jsonl" in bad.stderr
    # the run folder's compact records (only what changed) draw the same tree
    from mission.runfolder import TickDelta
    compact = tmp_path / "compact"
    compact.mkdir()
    delta = TickDelta()
    (compact / "ticks.jsonl").write_text("".join(json.dumps(delta.compact(r)) + "\n" for r in lines))
    again = cli("tree", "--run", str(compact), "--at", "0.15", "--format", "unicode")
    assert again.returncode == 0 and again.stdout == done.stdout and again.stderr == done.stderr
    assert cli("tree", "--run", str(compact), "--format", "dot").stdout == end.stdout


def test_scripted_robot_implements_the_port():
    from behaviours.robot import Robot
    from tests.scripted_robot import ScriptedRobot

    assert isinstance(ScriptedRobot(), Robot)


def test_png_refuses_to_write_binary_to_a_terminal(monkeypatch, capsys):
    from mission import cli as cli_main

    class Tty:
        def isatty(self):
            return True

        def write(self, text):
            raise AssertionError("nothing may be written to the terminal")

    monkeypatch.setattr(sys, "stdout", Tty())
    assert cli_main.main(["tree", "--format", "png"]) == 2
    err = capsys.readouterr().err
    assert "stdout is a terminal" in err and "-o FILE.png" in err


def test_config_given_a_scenario_says_which_file_it_expected():
    done = cli("tree", "--config", "mission/data/default_mission.yaml")
    assert done.returncode == 2
    assert "looks like a scenario file" in done.stderr and "Traceback" not in done.stderr
