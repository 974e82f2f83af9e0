"""Waiting for the world at start, visibly: the map, AMCL (re-sent the initial pose until its
``amcl_pose`` agrees), TF map -> base_link and a localized verdict of the health there (the scan
fits the map at the start pose), Nav2 active (``navigate_to_pose`` server ready and
the lifecycle nodes ``active``, as nav2_simple_commander's waitUntilNav2Active asks
``<node>/get_state``), the scan, and the camera pair (unless navigation only).

:class:`WorldWait` is advanced by its caller (the ``cone-mission robot`` spin loop) with the wall
clock: start-up waits for processes to appear, so it must end even while no ``/clock`` runs.
Every ``log_period_s`` it logs one line naming what is still missing; :meth:`WorldWait.missing`
names it for the exit message. A missing pose is "not localized", never "fine".
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable, Dict, List, Optional, Sequence

from planning.geometry import Pose2D, wrap_angle

try:
    from lifecycle_msgs.msg import State
    from lifecycle_msgs.srv import GetState
except ImportError:  # pragma: no cover - lifecycle_msgs comes with rclpy
    GetState = State = None


@dataclass
class WaitSettings:
    """Bounds of the start-up wait (wall seconds, metres, radians)."""

    timeout_s: float = 120.0
    log_period_s: float = 3.0
    initialpose_resend_s: float = 2.0
    initialpose_std_xy_m: float = 0.1    # the start is placed by hand: a tight spread, so AMCL's
    initialpose_std_yaw_rad: float = 0.1  # covariance reads "localized" from the first tick
    agree_xy_m: float = 0.5          # amcl_pose within this of the initial pose: AMCL took it
    agree_yaw_rad: float = 0.5
    lifecycle_nodes: Sequence[str] = ("amcl", "bt_navigator")
    need_camera: bool = True


@dataclass
class _Lifecycle:
    client: object
    future: object = None
    active: bool = False
    asked_at: float = -math.inf


@dataclass
class WorldWait:
    """The start-up wait over a :class:`mission.ros.adapter.RosRobot` (and its perception).

    initial_pose: the mission's start (map frame); None: not sent (AMCL localizes on its own).
    """

    robot: object
    settings: WaitSettings = field(default_factory=WaitSettings)
    initial_pose: Optional[Pose2D] = None
    perception: object = None
    log: Callable[[str], None] = print
    initialposes_sent: int = field(default=0, init=False)
    _started: Optional[float] = field(default=None, init=False)
    _last_log: float = field(default=-math.inf, init=False)
    _last_sent: float = field(default=-math.inf, init=False)
    _lifecycle: Dict[str, _Lifecycle] = field(default_factory=dict, init=False)

    def __post_init__(self):
        if GetState is not None:
            node = self.robot.node
            for name in self.settings.lifecycle_nodes:
                self._lifecycle[name] = _Lifecycle(
                    node.create_client(GetState, f"{name}/get_state", callback_group=self.robot.io_group))

    # -- the checks ----------------------------------------------------------------------
    def missing(self) -> List[str]:
        """What has not come yet, one phrase each (empty: the world is there)."""
        r, p = self.robot, self.robot.params
        out = []
        if not r.has_map():
            out.append(f"the map ({p['map_topic']})")
        amcl = r.amcl_pose()
        if amcl is None:
            out.append(f"AMCL's pose ({p['amcl_pose_topic']})")
        elif self.initial_pose is not None and not self._agrees(amcl):
            out.append(f"AMCL at the initial pose ({p['amcl_pose_topic']} at {amcl.x:.2f}, {amcl.y:.2f})")
        if r.lookup_transform(p["map_frame"], p["base_frame"]) is None:
            out.append(f"TF {p['map_frame']} -> {p['base_frame']}")
        elif not out:  # a pose at the start: its health must say localized too
            est = r.pose_estimate()
            if est is None or not est.localized:
                health = "none" if est is None else f"{est.health:.2f}"
                out.append(f"localized at the start (health {health}: is the config's start right?)")
        if not r.navigation.server_is_ready():
            out.append(f"Nav2 ({p['navigate_action']} server)")
        inactive = [n for n, lc in self._lifecycle.items() if not lc.active]
        if inactive:
            out.append("lifecycle active: " + ", ".join(inactive))
        if r.scan_summary() is None:
            out.append(f"the scan ({p['scan_topic']})")
        if self.settings.need_camera:
            problem = "no perception" if self.perception is None else self.perception.camera_problem()
            if problem:
                out.append(f"the camera pair ({problem})")
        return out

    def _agrees(self, amcl: Pose2D) -> bool:
        s, want = self.settings, self.initial_pose
        return (math.hypot(amcl.x - want.x, amcl.y - want.y) <= s.agree_xy_m
                and abs(wrap_angle(amcl.yaw - want.yaw)) <= s.agree_yaw_rad)

    # -- advancing -----------------------------------------------------------------------
    def step(self, wall_now: float) -> bool:
        """Advance (ask lifecycle states, re-send the initial pose, log); True once nothing is
        missing."""
        if self._started is None:
            self._started = wall_now
        self._ask_lifecycle(wall_now)
        missing = self.missing()
        if self.initial_pose is not None and any(m.startswith("AMCL") for m in missing) \
                and wall_now - self._last_sent >= self.settings.initialpose_resend_s:
            self._last_sent = wall_now
            self.initialposes_sent += 1
            self.robot.set_initial_pose(self.initial_pose, self.settings.initialpose_std_xy_m,
                                        self.settings.initialpose_std_yaw_rad)
        if not missing:
            return True
        if wall_now - self._last_log >= self.settings.log_period_s:
            self._last_log = wall_now
            self.log(f"waiting {wall_now - self._started:.0f} s for: " + "; ".join(missing))
        return False

    def timed_out(self, wall_now: float) -> bool:
        return self._started is not None and wall_now - self._started > self.settings.timeout_s

    def _ask_lifecycle(self, wall_now: float) -> None:
        for lc in self._lifecycle.values():
            if lc.active:
                continue
            if lc.future is not None and lc.future.done():
                try:
                    lc.active = lc.future.result().current_state.id == State.PRIMARY_STATE_ACTIVE
                except Exception:  # noqa: BLE001 - asked again below
                    lc.active = False
                lc.future = None
            if lc.future is None and not lc.active and wall_now - lc.asked_at >= 0.5 \
                    and lc.client.service_is_ready():
                lc.asked_at = wall_now
                lc.future = lc.client.call_async(GetState.Request())
