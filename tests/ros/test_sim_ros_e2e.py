"""End to end over real DDS on loopback: `cone-mission robot --use-sim-time` against
`cone-mission sim-ros` completes the default mission: success, no contact, no rule violation
(judged by the simulator's run folder on the true trajectory). Two processes, paced on /clock at
a real-time factor of 2 in lock-step with the mission's ticks (about two minutes of wall time), with
the simulator's truth localization (its MCL would double the CPU load of the two processes on
CI's two cores; the ROS plumbing under test is the same). At a factor of 4 the rendered camera
and the learned detector (40 frame pairs per wall second) overload the two cores: the mission
node's /tf fell seconds behind its /scan, the turning robot's pose froze and its health read a
kidnap that never happened (three false relocalizations a run, contact or a violation in most).

The world behaves like a stock robot: both run under the namespace /robot1 (relative names, /tf
remapped), Nav2 comes up only after 20 s of sim time (the mission waits for it, logging what is
missing), AMCL publishes nothing until the mission's initial pose arrives, the camera pair is
rendered, and kidnap_status is relayed (the silent path is tested in test_sim_ros_stock.py)."""
from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import pytest

from tests.ros.support import require_ros

require_ros()

try:
    from mission.scenario import default_scenario
    from mission.sim.backend import SimBackend  # noqa: F401
    import mission.runfolder  # noqa: F401
    import mission.judge  # noqa: F401
except ImportError as err:  # pragma: no cover - until the simulator is on this branch
    pytest.skip(f"simulator not available here ({err})", allow_module_level=True)

TEST_TIME_LIMIT_S = 280.0
RTF = float(os.environ.get("CONE_MISSION_SIM_ROS_RTF", 2.0))
ROOT = Path(__file__).resolve().parents[2]


def test_default_mission_over_ros(tmp_path):
    scenario = default_scenario()
    cfg = tmp_path / "mission.yaml"
    s, g = scenario.start, scenario.goal
    cfg.write_text(f"start: [{s.x}, {s.y}, {math.degrees(s.yaw)}]\n"
                   f"goal: [{g.x}, {g.y}, {math.degrees(g.yaw)}]\n")
    domain = os.environ["ROS_DOMAIN_ID"]
    common = ["--localhost", "--domain-id", domain, "--json"]
    sim_log = (tmp_path / "sim.err").open("w")
    robot_log = (tmp_path / "robot.err").open("w")
    ns = ["--namespace", "/robot1"]
    sim = subprocess.Popen([sys.executable, "-m", "mission.cli", "sim-ros", "--rtf", str(RTF), "--lockstep",
                            "--localization", "truth", "--camera", "rendered", "--kidnap-status",
                            "--nav2-delay", "20"] + ns + [
                            "--out", str(tmp_path / "sim"), "--wall-timeout", "220"] + common,
                           cwd=ROOT, stdout=subprocess.PIPE, stderr=sim_log, text=True)
    robot = subprocess.Popen([sys.executable, "-m", "mission.cli", "robot", "--use-sim-time",
                              "--params", str(ROOT / "ros/params/mission.yaml"), "--config", str(cfg),
                              "--no-undock", "--wall-timeout", "240", "--out", str(tmp_path / "robot")]
                             + ns + common, cwd=ROOT, stdout=subprocess.PIPE, stderr=robot_log, text=True)
    try:
        sim_out, _ = sim.communicate(timeout=250)
        summary = json.loads(sim_out.strip().splitlines()[-1])
        try:  # the mission ends with the world when the goal was reached
            robot_out, _ = robot.communicate(timeout=20 if summary["reason"] == "goal_reached" else 2)
        except subprocess.TimeoutExpired:
            robot.kill()
            robot_out, _ = robot.communicate(timeout=10)
    finally:
        for proc in (sim, robot):
            if proc.poll() is None:
                proc.kill()
                proc.wait(timeout=10)
        sim_log.close()
        robot_log.close()
    assert summary["reason"] == "goal_reached", (summary, (tmp_path / "sim.err").read_text()[-2000:],
                                                 decisions(tmp_path / "robot" / "events.jsonl"))
    assert robot.returncode == 0, (tmp_path / "robot.err").read_text()[-3000:]
    outcome = json.loads(robot_out.strip().splitlines()[-1])
    assert outcome["success"] and outcome["reason"] == "goal_reached"
    assert summary["collisions"] == 0 and summary["cone_violations"] == 0
    assert summary["success"]
    assert summary["kidnaps"] == scenario_kidnaps(scenario)
    for name in ("summary.json", "trajectory.csv", "events.jsonl", "scenario.yaml"):
        assert (tmp_path / "sim" / name).is_file(), name
    assert json.loads((tmp_path / "sim" / "summary.json").read_text())["success"]
    events = (tmp_path / "robot" / "events.jsonl").read_text()
    assert "relocalized" in events and "final_goal_reached" in events
    assert "sensor_missing" not in events  # kidnap_status relayed here
    log = (tmp_path / "robot.err").read_text()
    assert "Nav2 (navigate_to_pose server)" in log  # it waited for the late Nav2, visibly
    before = log.split("the world is there")[0]
    assert "AMCL's pose (amcl_pose)" in before  # no pose before the mission's initial pose
    assert "initial pose sent 0x" not in log


def decisions(events: Path, last: int = 40) -> str:
    """The mission's last decisions (targets, goals, failures), one line each: what a failed
    run's message needs to say why it took so long."""
    keep = ("target_selected", "goal_requested", "waypoint_reached", "waypoint_attempt_failed",
            "waypoint_failed", "final_goal_attempt_failed", "final_goal_failed", "relocalized",
            "kidnap_detected", "mission_end")
    try:
        rows = [json.loads(line) for line in events.read_text().splitlines() if line.strip()]
    except (OSError, ValueError) as err:
        return f"no events ({err})"
    lines = [" ".join(f"{k}={v}" for k, v in e.items() if k != "pose") for e in rows if e.get("type") in keep]
    return "\n".join(lines[-last:])


def scenario_kidnaps(scenario) -> int:
    return sum(1 for k in scenario.kidnaps if k.at < 600)
