"""`cone-mission robot` against `cone-mission sim-ros` set up as a stock TurtleBot4 with no
camera pipeline and no kidnap_status relay (the republisher's default), over DDS on loopback:

1. without the camera pair the mission refuses to start: exit 2 within its wait timeout, one
   line naming the camera topics;
2. with --no-camera it runs (navigation only, with a warning); with no kidnap_status it says so
   (naming the republisher setting) and goes on, on the silent-kidnap path; SIGINT mid-goal
   cancels the goal, sends a zero velocity on the mission's motion topic (seen here), prints the
   summary and exits 130.
One sim-ros process serves both mission runs (about 40 s of wall time)."""
from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tests.ros.support import require_ros

require_ros()

try:
    from mission.scenario import default_scenario
    from mission.sim.backend import SimBackend  # noqa: F401
except ImportError as err:  # pragma: no cover
    pytest.skip(f"simulator not available here ({err})", allow_module_level=True)

from geometry_msgs.msg import TwistStamped  # noqa: E402
from std_msgs.msg import String  # noqa: E402

from mission.ros import qos  # noqa: E402
from tests.ros.support import SpunContext, wait_until  # noqa: E402

TEST_TIME_LIMIT_S = 150.0
ROOT = Path(__file__).resolve().parents[2]


def _robot(tmp_path, cfg, name, extra):
    log = (tmp_path / f"{name}.err").open("w")
    proc = subprocess.Popen(
        [sys.executable, "-m", "mission.cli", "robot",
         "--params", str(ROOT / "ros/params/mission.yaml"), "--config", str(cfg), "--no-undock",
         "--localhost", "--domain-id", os.environ["ROS_DOMAIN_ID"], "--json",
         "--wall-timeout", "90", "--out", str(tmp_path / name)] + extra,
        cwd=ROOT, stdout=subprocess.PIPE, stderr=log, text=True)
    return proc, log


def _end(proc, timeout=10):
    if proc.poll() is None:
        proc.kill()
    proc.wait(timeout=timeout)


@pytest.fixture
def stock_sim(tmp_path):
    scenario = default_scenario()
    cfg = tmp_path / "mission.yaml"
    s, g = scenario.start, scenario.goal
    cfg.write_text(f"start: [{s.x}, {s.y}, {math.degrees(s.yaw)}]\n"
                   f"goal: [{g.x}, {g.y}, {math.degrees(g.yaw)}]\n")
    sim_log = (tmp_path / "sim.err").open("w")
    sim = subprocess.Popen(
        [sys.executable, "-m", "mission.cli", "sim-ros", "--rtf", "4", "--localization", "truth",
         "--camera", "none", "--localhost", "--domain-id", os.environ["ROS_DOMAIN_ID"],
         "--wall-timeout", "120", "--json"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=sim_log, text=True)
    yield cfg
    _end(sim)
    sim_log.close()


def test_missing_camera_exit_2_then_no_camera_runs_then_sigint_stops_the_base(stock_sim, tmp_path):
    cfg = stock_sim
    # 1. the camera pair never comes: exit 2, naming the topics. On wall time: no /clock
    # subscriber yet, so the world stays paused at t = 0 (its scenario's kidnap comes later)
    proc, log = _robot(tmp_path, cfg, "camera", ["--wait-timeout", "8"])
    try:
        proc.communicate(timeout=60)
    finally:
        _end(proc)
        log.close()
    err = (tmp_path / "camera.err").read_text()
    assert proc.returncode == 2, err[-2000:]
    errors = [line for line in err.splitlines() if line.startswith("cone-mission robot: error:")]
    assert len(errors) == 1, err[-2000:]
    last = errors[0]
    assert last.startswith("cone-mission robot: error: never came within 8 s:"), last
    assert "camera pair" in last and "oakd/stereo/image_raw" in last and "oakd/rgb/preview/image_raw" in last
    assert "waiting" in err  # it said what it was waiting for while it waited

    # 2. navigation only: runs, says kidnap_status is missing, stops cleanly on SIGINT
    watch = SpunContext()
    seen = []
    node = watch.add(__import__("rclpy").create_node("motion_watch", context=watch.context))
    node.create_subscription(TwistStamped, "cmd_vel_nav",
                             lambda m: seen.append((time.monotonic(), m.twist.linear.x, m.twist.angular.z)),
                             qos.COMMAND)
    status = []
    node.create_subscription(String, "cone_mission/status", lambda m: status.append(json.loads(m.data)),
                             qos.LATCHED)
    watch.start()
    proc, log = _robot(tmp_path, cfg, "nocam", ["--use-sim-time", "--no-camera", "--wait-timeout", "40"])
    try:
        events = tmp_path / "nocam" / "events.jsonl"
        assert wait_until(lambda: events.is_file() and "sensor_missing" in events.read_text()
                          and "goal_requested" in events.read_text(), timeout=60.0), \
            (tmp_path / "nocam.err").read_text()[-2000:]
        ticks_then = (tmp_path / "nocam" / "ticks.jsonl").read_text().count("\n")
        time.sleep(1.0)
        assert (tmp_path / "nocam" / "ticks.jsonl").read_text().count("\n") > ticks_then  # goes on
        goals_before = events.read_text().count("goal_requested")
        t_signal = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=30)
    finally:
        _end(proc)
        log.close()
        watch.close()
    err = (tmp_path / "nocam.err").read_text()
    assert proc.returncode == 130, err[-2000:]
    summary = json.loads(out.strip().splitlines()[-1])
    assert summary["reason"] == "interrupted" and summary["signal"] == "SIGINT"
    assert not summary["success"] and summary["ticks"] > 0
    assert "--no-camera: navigation only" in err
    assert "no kidnap_status message in" in err and "republisher.yaml" in err
    assert any(st["kidnap_status"] == "missing" for st in status), status[-3:]  # the state, published
    assert any(t > t_signal and v == 0.0 and w == 0.0 for t, v, w in seen), seen[-5:]
    assert "Traceback" not in err and "never retrieved" not in err
    # ticking stopped at the signal: no tick saw the goal the stop canceled (and retried it);
    # a tick between reading goals_before and the signal may still have asked for one
    records = [json.loads(line) for line in events.read_text().splitlines()]
    assert not [r for r in records if r["type"] == "final_goal_attempt_failed"
                and r.get("status") == "canceled"], records[-3:]
    assert events.read_text().count("goal_requested") <= goals_before + 1
