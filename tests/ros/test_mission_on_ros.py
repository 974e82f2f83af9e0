"""The mission tree ticked on ROS (mission/ros/runner.py) over the adapter and fake Nav2/AMCL/
Create3 nodes: the final goal is sent, a kidnap message preempts navigation and leads to the
reinitialize call and the relocalize manoeuvre, then the mission ends at the goal."""
from __future__ import annotations

import threading
import time

import pytest

from tests.ros.support import require_ros

require_ros()

import rclpy  # noqa: E402
from std_msgs.msg import String  # noqa: E402
from std_srvs.srv import Trigger  # noqa: E402

from behaviours.config import load_config  # noqa: E402
from mission.ros.adapter import RosRobot  # noqa: E402
from mission.ros.runner import RosMission  # noqa: E402
from tests.ros.fakes import FakeNav2  # noqa: E402
from tests.ros.support import SpunContext, wait_until  # noqa: E402

CONFIG = """\
start: [0.0, 0.0, 0.0]
goal: [5.0, 0.0, 0.0]
tick_rate_hz: 20.0
view_around: {enabled: false}
relocalize: {circle_radius_m: 0.05, circle_speed_m_s: 0.2, settle_s: 0.2}
"""


@pytest.fixture
def world(tmp_path):
    fake_ctx = SpunContext()
    fake = FakeNav2(fake_ctx.context)
    fake_ctx.add(fake.node)
    fake_ctx.start()
    ctx = SpunContext()
    node = rclpy.create_node("cone_mission", context=ctx.context)
    robot = RosRobot(node=node)
    path = tmp_path / "mission.yaml"
    path.write_text(CONFIG)
    mission = RosMission(robot, load_config(path), out_dir=tmp_path / "run", undock=False)
    ctx.add(node)
    # the world keeps publishing as a robot does: TF, AMCL, scan
    stop = threading.Event()

    def publish_world():
        while not stop.wait(0.05):
            # stamped now: an old amcl_pose without TF is rightly treated as "not localized"
            fake.publish_amcl(time.time(), 0.0, 0.0, 0.0, std_xy=0.05, std_yaw=0.05)
            fake.publish_scan([5.0] * 90, frame="base_link")
            fake.publish_kidnap(fake.lifted)  # the Create3 republishes its kidnap status

    fake.lifted = False
    fake.publish_tf("map", "base_link", 0.0, 0.0, 0.0, 0.0, static=True)  # latched
    th = threading.Thread(target=publish_world, daemon=True)
    th.start()
    ctx.start()
    yield fake, robot, mission, tmp_path
    stop.set()
    th.join(timeout=2)
    mission.close()
    fake.stop()
    ctx.close()
    fake_ctx.close()


def test_kidnap_preempts_navigation_then_reinitialize_then_goal(world):
    fake, robot, mission, tmp = world
    # start sequence: initial pose from the config, then the final goal
    assert wait_until(lambda: len(fake.initialposes) >= 1)
    assert wait_until(lambda: len(fake.goals) >= 1 and fake.active_goal is not None)
    goal = fake.goals[-1].pose.pose.position
    assert (goal.x, goal.y) == pytest.approx((5.0, 0.0))
    cancels_before = fake.cancel_requests
    # lifted: navigation is canceled within a few ticks
    fake.lifted = True
    assert wait_until(lambda: fake.cancel_requests > cancels_before, period=0.05)
    assert wait_until(lambda: "canceled" in fake.outcomes)
    assert fake.reinit_calls == 0, [(round(e["t"], 2), e["type"]) for e in mission.events]  # nothing before the robot is set down
    # set down: the relocalize branch asks AMCL to reinitialize and manoeuvres
    fake.lifted = False
    assert wait_until(lambda: fake.reinit_calls >= 1, period=0.05)
    assert wait_until(lambda: any(abs(v) > 0 for v, _, _ in fake.cmd_vel))
    # relocalized: the final goal is sent again; the fake Nav2 reaches it
    n_goals = len(fake.goals)
    assert wait_until(lambda: len(fake.goals) > n_goals, 15.0)
    fake.mode = "succeed"
    assert wait_until(mission.done.is_set, 10.0)
    assert mission.outcome.success and mission.outcome.reason == "goal_reached"
    types = [e["type"] for e in mission.events]
    order = ["kidnap_detected", "goal_cancel", "placed_down", "relocalize_start", "relocalized",
             "final_goal_reached", "mission_end"]
    assert [t for t in types if t in order] == order
    assert (tmp / "run" / "ticks.jsonl").stat().st_size > 0
    assert wait_until(lambda: fake.cmd_vel[-1][:2] == (0.0, 0.0))  # stopped at the end


def test_tree_state_topic_and_dot_service(world):
    import json

    fake, robot, mission, tmp = world
    got, events = [], []
    fake.node.create_subscription(String, "cone_mission/tree", lambda m: got.append(m.data), 1)
    fake.node.create_subscription(String, "cone_mission/events", lambda m: events.append(json.loads(m.data)), 10)
    assert wait_until(lambda: bool(got), 10.0)
    assert "final goal" in got[-1] and "kidnap guard" in got[-1]
    # every event goes out on cone_mission/events too, as on a sim run's /cone_mission/events
    assert wait_until(lambda: fake.node.count_publishers("cone_mission/events") > 0, 10.0)
    probe = {"t": 1.5, "type": "probe", "note": "from the test"}

    def arrived() -> bool:
        mission._emit(dict(probe))
        return wait_until(lambda: probe in events, 0.5)
    assert wait_until(arrived, 10.0, period=0.1)
    assert probe in mission.events
    cli = fake.node.create_client(Trigger, "cone_mission/get_tree_dot")
    assert cli.wait_for_service(timeout_sec=5.0)
    fut = cli.call_async(Trigger.Request())
    assert wait_until(fut.done)
    assert fut.result().success and fut.result().message.lstrip().startswith("digraph")


def test_cli_robot_command_completes_against_fake_nav2(tmp_path):
    """`cone-mission robot --params ros/params/mission.yaml` in its own process (own DDS
    participant) reaches the final goal served by the fake Nav2 of this process."""
    import json
    import os
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[2]
    cfg = tmp_path / "mission.yaml"
    cfg.write_text(CONFIG)
    fake_ctx = SpunContext()
    fake = FakeNav2(fake_ctx.context, with_lifecycle=True)
    fake_ctx.add(fake.node)
    fake_ctx.start()
    stop = threading.Event()

    def world():
        fake.publish_tf("map", "base_link", 0.0, 0.0, 0.0, 0.0, static=True)
        fake.publish_map()
        while not stop.wait(0.05):
            # stamped now: an old amcl_pose without TF is rightly treated as "not localized".
            # Like AMCL at start-up, it is elsewhere until the config's start comes on initialpose
            x = 0.0 if fake.initialposes else 1.5
            fake.publish_amcl(time.time(), x, 0.0, 0.0, std_xy=0.05, std_yaw=0.05)
            fake.publish_scan([5.0] * 90, frame="base_link")
            if fake.goals and fake.active_goal is not None:
                fake.mode = "succeed"

    th = threading.Thread(target=world, daemon=True)
    th.start()
    try:
        proc = subprocess.run(
            [sys.executable, "-m", "mission.cli", "robot", "--params", str(root / "ros/params/mission.yaml"),
             "--config", str(cfg), "--localhost", "--domain-id", os.environ["ROS_DOMAIN_ID"],
             "--no-undock", "--no-camera", "--wait-timeout", "20", "--wall-timeout", "40", "--json",
             "--out", str(tmp_path / "run")],
            cwd=root, capture_output=True, text=True, timeout=60)
        assert proc.returncode == 0, proc.stderr[-2000:]
        summary = json.loads(proc.stdout.strip().splitlines()[-1])
        assert summary["success"] and summary["reason"] == "goal_reached"
        assert fake.goals[0].pose.pose.position.x == pytest.approx(5.0)
        assert len(fake.initialposes) >= 1  # the config's start on initialpose
        assert (tmp_path / "run" / "events.jsonl").read_text().count("mission_end") == 1
    finally:
        stop.set()
        th.join(timeout=2)
        fake.stop()
        fake_ctx.close()
