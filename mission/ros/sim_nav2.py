"""The stand-in Nav2 of ``cone-mission sim-ros``, over the simulator's navigation server:
``navigate_to_pose`` (a newly accepted goal preempts, i.e. aborts, the running one; cancel;
feedback ``distance_remaining``; the result from the simulated goal status), the behavior
server's ``spin``, ``backup``, ``drive_on_heading`` and ``wait`` (carried out with the simulated
base, bounded by their time allowance in sim time), ``bt_navigator/get_state`` (lifecycle
``active``), and the costmap clear / AMCL reinitialize services (answered when the simulated
call succeeds; a failed call is never answered, so the client times out).

Like a stock robot's Nav2 these servers may come up late: :meth:`SimNav2.bring_up` creates the
navigation and behaviour servers when called (sim-ros calls it at ``nav2_delay_s`` of sim time);
the services of map_server / AMCL exist from the start.
"""
from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, Dict, List, Optional, Tuple

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.task import Future

from lifecycle_msgs.msg import State
from lifecycle_msgs.srv import GetState
from nav2_msgs.action import NavigateToPose
from nav2_msgs.srv import ClearEntireCostmap
from std_srvs.srv import Empty

from behaviours.robot import CallStatus, GoalStatus
from mission.ros.messages import pose2d_of, seconds
from planning.geometry import Pose2D, wrap_angle

try:
    from nav2_msgs.action import BackUp, DriveOnHeading, Spin, Wait
except ImportError:  # pragma: no cover - an older nav2_msgs: no behaviour servers
    BackUp = DriveOnHeading = Spin = Wait = None

SPIN_SPEED_RAD_S = 0.5  # rad/s: the behaviour server's turn rate (within TB4's 0.4-1.0)


@dataclass(eq=False)
class Manoeuvre:
    """A behaviour being carried out: started at sim time ``t0`` (s) from odometry pose
    ``start``; ``turned`` is the accumulated |yaw change| (rad); ``outcome`` None while running,
    then succeeded | timeout | canceled | stopped; ``stop`` (canceled | stopped): asked by the
    server's thread, carried out on the next sim step."""

    name: str
    req: Any
    t0: float
    start: Pose2D
    allowance: float
    v: float
    w: float
    prev: Optional[Pose2D] = None
    turned: float = 0.0
    elapsed: float = 0.0
    outcome: Optional[str] = None
    stop: Optional[str] = None

    def __post_init__(self):
        self.prev = self.prev or self.start


class SimNav2:
    """Nav2's servers for sim-ros. ``sim`` is the :class:`mission.ros.sim_node.SimRosServer`
    (its lock, backend, scenario, stop event and goal bookkeeping)."""

    def __init__(self, sim, node, group):
        self.sim, self.node, self.group = sim, node, group
        self.up = False
        self._active_handle = None
        self._sim_goal: Dict[Any, int] = {}
        self._pending_calls: List[Tuple[Any, Future]] = []
        self._manoeuvres: List[Manoeuvre] = []
        node.create_service(ClearEntireCostmap, "local_costmap/clear_entirely_local_costmap",
                            self._on_clear, callback_group=group)
        node.create_service(Empty, "reinitialize_global_localization", self._on_reinit,
                            callback_group=group)
        node.create_service(GetState, "amcl/get_state", self._on_get_state, callback_group=group)
        self._servers: List[Any] = []

    def bring_up(self) -> None:
        """Create navigate_to_pose, the behaviour servers and bt_navigator/get_state (once)."""
        if self.up:
            return
        self.up = True
        n, g = self.node, self.group
        self._servers.append(ActionServer(
            n, NavigateToPose, "navigate_to_pose", execute_callback=self._execute,
            goal_callback=lambda r: GoalResponse.ACCEPT, handle_accepted_callback=self._on_accepted,
            cancel_callback=lambda h: CancelResponse.ACCEPT, callback_group=g))
        if Spin is not None:
            for kind, name in ((Spin, "spin"), (BackUp, "backup"), (DriveOnHeading, "drive_on_heading"),
                               (Wait, "wait")):
                self._servers.append(ActionServer(
                    n, kind, name, execute_callback=lambda h, kind=kind, name=name: self._behave(kind, name, h),
                    cancel_callback=lambda h: CancelResponse.ACCEPT, callback_group=g))
        n.create_service(GetState, "bt_navigator/get_state", self._on_get_state, callback_group=g)
        n.get_logger().info("Nav2 stand-in up: navigate_to_pose, behaviour servers, bt_navigator active")

    # ------------------------------------------------------------------ services
    @staticmethod
    def _on_get_state(request, response):
        response.current_state.id = State.PRIMARY_STATE_ACTIVE
        response.current_state.label = "active"
        return response

    async def _on_clear(self, request, response):
        with self.sim.lock:
            call = self.sim.backend.clear_local_costmap()
        if await self._wait_call(call):
            return response
        return await Future()  # a failed call is never answered: the client times out

    async def _on_reinit(self, request, response):
        with self.sim.lock:
            call = self.sim.backend.request_relocalization(None)
        if await self._wait_call(call):
            return response
        return await Future()

    def _wait_call(self, call) -> Future:
        fut = Future()
        with self.sim.lock:
            self._pending_calls.append((call, fut))
        return fut

    def resolve_calls(self) -> None:
        """Answer the service calls whose simulated call succeeded (under the sim's lock)."""
        for call, fut in list(self._pending_calls):
            if call.done:
                self._pending_calls.remove((call, fut))
                if call.status is CallStatus.SUCCEEDED:
                    fut.set_result(True)

    # ------------------------------------------------------------------ navigation
    def _on_accepted(self, handle) -> None:
        goal = pose2d_of(handle.request.pose.pose)
        with self.sim.lock:
            self._sim_goal[id(handle)] = self.sim.backend.navigate_to(goal)  # preempts the old goal
            self._active_handle = handle
        handle.execute()

    def _execute(self, handle):
        sim = self.sim
        result = NavigateToPose.Result()
        gid = self._sim_goal.get(id(handle))
        g = handle.request.pose.pose.position
        goal_xy = Pose2D(g.x, g.y)
        while True:
            with sim.lock:
                preempted = self._active_handle is not handle
                state = sim.backend.goal_state(gid) if gid is not None else None
            if sim.stop_event.is_set() or preempted:
                handle.abort()  # Nav2 aborts a preempted goal
                return result
            if handle.is_cancel_requested:
                with sim.lock:
                    sim.backend.cancel_goal(gid)
                handle.canceled()
                return result
            if state is not None and state.status.done:
                with sim.lock:
                    sim.goal_results.append((sim.backend.time, state.status.value, goal_xy))
                if state.status is GoalStatus.SUCCEEDED:
                    handle.succeed()
                    if sim.stop_on_goal and goal_xy.distance_to(sim.scenario.goal) < 0.1:
                        sim.reason = sim.reason or "goal_reached"
                else:
                    result.error_code = 9000
                    result.error_msg = f"simulated navigation: {state.status.value}"
                    handle.abort()
                return result
            if state is not None and state.distance_remaining is not None:
                fb = NavigateToPose.Feedback()
                fb.distance_remaining = float(state.distance_remaining)
                handle.publish_feedback(fb)
            time.sleep(0.02)

    # ------------------------------------------------------------------ behaviours
    def _behave(self, kind, name: str, handle):
        """Serve one behaviour: hand it to :meth:`control_manoeuvres` (which steers it on every
        sim step, under the sim's lock) and answer when it ends, is canceled or the sim stops.

        After the start this thread polls without the sim's lock: the sim loop steps back to
        back when it runs behind its real-time factor and then rarely lets another thread take
        the lock, which held a Wait's answer back by seconds of sim time (past the client's
        ROS-time deadline)."""
        sim, b = self.sim, self.sim.backend
        result = kind.Result()
        req = handle.request
        with sim.lock:
            allowance = seconds(req.time) if name == "wait" else seconds(req.time_allowance)
            m = Manoeuvre(name, req, b.time, self._odom(), allowance, *self._command(name, req))
            self._manoeuvres.append(m)
        while True:
            if m.outcome is None and m.stop is None and (handle.is_cancel_requested or sim.stop_event.is_set()):
                m.stop = "canceled" if handle.is_cancel_requested else "stopped"
            if m.outcome is None and sim.stop_event.is_set():
                with sim.lock:           # the sim loop has ended (or is ending): no next step
                    self._finish(m, m.stop or "stopped")
            outcome, elapsed = m.outcome, m.elapsed
            if outcome == "succeeded":
                result.total_elapsed_time.sec = int(elapsed)
                handle.succeed()
                return result
            if outcome == "canceled":
                handle.canceled()
                return result
            if outcome is not None:
                result.error_code = getattr(kind.Result, "TIMEOUT", 0)
                result.error_msg = "time allowance exceeded" if outcome == "timeout" else "stopped"
                handle.abort()
                return result
            time.sleep(0.01)

    def _finish(self, m: Manoeuvre, outcome: str) -> None:
        """End ``m`` with ``outcome`` and stop the base (under the sim's lock)."""
        if m.outcome is None:
            m.outcome = outcome
            self.sim.backend.drive(0.0, 0.0)
        if m in self._manoeuvres:
            self._manoeuvres.remove(m)

    def control_manoeuvres(self) -> None:
        """Steer the running behaviours before a sim step (under the sim's lock), so that a
        behaviour ends within one step of its target whatever the wall-clock timing; carry
        out the stops the server's threads asked for."""
        b = self.sim.backend
        for m in list(self._manoeuvres):
            if m.outcome is None and m.stop is not None:
                self._finish(m, m.stop)
                continue
            now, odom = b.time, self._odom()
            m.turned += abs(wrap_angle(odom.yaw - m.prev.yaw))
            m.prev, m.elapsed = odom, now - m.t0
            if self._reached(m.name, m.req, m.start, odom, m.turned, m.elapsed):
                self._finish(m, "succeeded")
            elif m.name != "wait" and m.elapsed > m.allowance:
                self._finish(m, "timeout")
            else:
                b.drive(*self._slowed(m.name, m.req, m.v, m.w, m.start, odom, m.turned))

    def _odom(self) -> Pose2D:
        b = self.sim.backend
        return b.odom_pose() if callable(b.odom_pose) else b.odom_pose

    @staticmethod
    def _command(name: str, req) -> Tuple[float, float]:
        if name == "spin":
            return 0.0, math.copysign(SPIN_SPEED_RAD_S, req.target_yaw)
        if name in ("backup", "drive_on_heading"):
            return float(req.speed), 0.0
        return 0.0, 0.0

    @staticmethod
    def _slowed(name: str, req, v: float, w: float, start: Pose2D, odom: Pose2D,
                turned: float) -> Tuple[float, float]:
        """The command, slowed down near the target (2 x the remainder per second, at least
        a tenth of the speed), so a late sample overshoots little."""
        if name == "spin":
            left = abs(req.target_yaw) - turned
            return v, math.copysign(min(abs(w), max(0.1 * abs(w), 2.0 * left)), w)
        if name in ("backup", "drive_on_heading"):
            left = abs(req.target.x) - start.distance_to(odom)
            return math.copysign(min(abs(v), max(0.1 * abs(v), 2.0 * left)), v), w
        return v, w

    @staticmethod
    def _reached(name: str, req, start: Pose2D, odom: Pose2D, turned: float, elapsed: float) -> bool:
        """Whether the behaviour is done: ``turned`` is the accumulated |yaw change| (rad)."""
        if name == "spin":
            return turned >= abs(req.target_yaw) - 0.02 or abs(req.target_yaw) < 1e-3
        if name in ("backup", "drive_on_heading"):
            return start.distance_to(odom) >= abs(req.target.x) - 0.005
        return elapsed >= seconds(req.time)
