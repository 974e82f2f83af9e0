"""sim-ros's stand-in behavior server (mission/ros/sim_nav2.py) carries out the adapter's
manoeuvres on the simulated base: Spin turns by the asked angle, BackUp drives straight back,
Wait waits, all on sim time; Nav2 comes up only after its delay. In-process: the sim in one
context, the adapter (use_sim_time) in another, DDS on loopback."""
from __future__ import annotations

import dataclasses
import math

import pytest

from tests.ros.support import require_ros

require_ros()

try:
    from mission.scenario import default_scenario
    from mission.sim.backend import SimBackend
    from mission.sim.params import SimParams
    from mission.sim.run import load_grid
except ImportError as err:  # pragma: no cover
    pytest.skip(f"simulator not available here ({err})", allow_module_level=True)

import rclpy  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402

from behaviours.robot import CallStatus  # noqa: E402
from mission.ros.adapter import RosRobot  # noqa: E402
from mission.ros.sim_node import MAX_CATCH_UP_S, SimRosServer, pace  # noqa: E402
from planning.geometry import wrap_angle  # noqa: E402
from tests.ros.support import SpunContext, wait_until  # noqa: E402

TEST_TIME_LIMIT_S = 90.0


def test_pace_sleeps_when_ahead_and_catches_up_a_little_only():
    assert pace(100.0, 2.0, 2.0, 100.5) == (100.0, pytest.approx(0.5))      # 1 s of sim due at 101
    assert pace(100.0, 2.0, 2.0, 101.05) == (100.0, 0.0)                    # a little behind
    start, pause = pace(100.0, 2.0, 2.0, 103.0)                             # a 2 s stall
    assert pause == 0.0 and start + 2.0 / 2.0 - 103.0 == pytest.approx(-MAX_CATCH_UP_S)


def test_after_a_stall_sim_time_never_runs_faster_than_the_factor():
    """A loop of 0.05 s steps costing 1 ms of wall time each, stalled once for 2 s: over any
    stretch after the stall, sim time advances at most rtf x (wall time + MAX_CATCH_UP_S)."""
    rtf, dt, wall, start, t = 2.0, 0.05, 0.0, 0.0, 0.0
    trace = []
    for step in range(400):
        t += dt
        wall += 0.001 + (2.0 if step == 100 else 0.0)
        start, pause = pace(start, t, rtf, wall)
        wall += pause
        trace.append((wall, t))
    after = [(w, s) for w, s in trace if w > trace[100][0]]
    w0, t0 = after[0]
    assert all(s - t0 <= rtf * (w - w0 + MAX_CATCH_UP_S) + dt for w, s in after)
    (wa, ta), (wb, tb) = trace[300], trace[-1]
    assert (tb - ta) / (wb - wa) == pytest.approx(rtf, rel=0.01)             # on pace again


@pytest.fixture
def sim_and_robot():
    scenario = default_scenario()
    grid = load_grid(scenario)
    params = dataclasses.replace(SimParams(), localization="truth") \
        if hasattr(SimParams(), "localization") else SimParams()
    backend = SimBackend(scenario, grid, params, scenario.seed)
    sim_ctx = SpunContext(threads=6)
    node = sim_ctx.add(rclpy.create_node("sim_ros", context=sim_ctx.context))
    # rtf 2: a call's answer margin (behaviors.ANSWER_MARGIN_S) is ROS time, so at rtf 4 a slow
    # machine's DDS round trip (wall time) could outlast it
    sim = SimRosServer(backend, scenario, grid, node, rtf=2.0, camera="none", wait_for_clock_s=20.0,
                       stop_on_goal=False, wall_limit_s=80.0, nav2_delay_s=2.0,
                       amcl_needs_initial_pose=False)
    sim_ctx.start()
    ctx = SpunContext()
    rnode = rclpy.create_node("cone_mission", context=ctx.context,
                              parameter_overrides=[Parameter("use_sim_time", value=True)])
    robot = RosRobot(node=rnode)
    ctx.add(rnode)
    ctx.start()
    sim.start()
    yield sim, robot, backend
    robot.close()
    sim.stop()
    ctx.close()
    sim_ctx.close()


def test_spin_backup_wait_on_the_simulated_base(sim_and_robot):
    sim, robot, backend = sim_and_robot
    assert not sim.nav2.up
    assert wait_until(lambda: all(robot.behaviors.server_is_ready(k) for k in ("spin", "backup", "wait")), 30.0)
    assert backend.time >= 2.0  # not before its delay
    start = backend.true_pose
    spin = robot.spin(math.pi / 2, 20.0)
    assert wait_until(lambda: spin.done, 30.0)
    assert spin.status is CallStatus.SUCCEEDED, spin.error
    turned = wrap_angle(backend.true_pose.yaw - start.yaw)
    assert turned == pytest.approx(math.pi / 2, abs=0.15)
    before = backend.true_pose
    back = robot.back_up(0.2, 0.1, 20.0)
    assert wait_until(lambda: back.done, 30.0)
    assert back.status is CallStatus.SUCCEEDED, back.error
    after = backend.true_pose
    moved = before.inverse_transform_point(after.x, after.y)  # in the robot's frame before
    assert moved.x == pytest.approx(-0.2, abs=0.04) and abs(moved.y) < 0.03
    t0 = backend.time
    wait = robot.wait(1.0)
    assert wait_until(lambda: wait.done, 20.0)
    assert wait.status is CallStatus.SUCCEEDED and backend.time - t0 >= 1.0
