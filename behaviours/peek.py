"""peek for partner: before driving past a single cone, turn in place to look where its gate
partner could hide.

A gate at a junction may show the camera one cone only: its partner stands behind a wall
corner or outside the field of view, and the single-cone pass sweeps it on the wrong side.
When the pursued target is a single cone, this looks for the free cells near the cone that the
camera has not had in view (``camera_coverage``) and could see from where the robot stands by
turning (:func:`behaviours.coverage.partner_cells`); with enough of them it stops, turns in
place towards them and looks for a moment. If the partner is there the gate tracker makes the
single a gate and the waypoint follows it; a pure rotation passes no cone (SPEC section 1).
"""
from __future__ import annotations

import math
from typing import Optional

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.blackboard import Target
from behaviours.coverage import PartnerCells, camera_from, partner_cells, peek_heading
from behaviours.view_around import turn_rate
from planning.geometry import Point2D, wrap_angle


class PeekForPartner(MissionBehaviour):
    """peek for partner -- SUCCESS at once unless the pursued target is a single cone with at
    least ``peek.min_cells`` candidate partner cells (free, 0.6-2.5 m from the cone, within
    1.8 m of the robot and of the way robot -> target -> goal, not yet covered, visible from
    here by turning, outside the current view); then stop, turn in place (the view-around
    rate profile) until the farthest of them on the side holding most is ``view_margin_deg``
    inside the view (the turn sweeps the view over the others), pause ``pause_s``, turn back
    to the heading it started from (the navigator's; a robot left facing a wall near the cone
    could not drive on: the controller arcs below its rotate-to-heading angle and the
    collision monitor stops it) and succeed. At most ``max_peeks`` per target, each ``min_travel_m`` from where the last one
    stood; FAILURE when a turn has no pose estimate. The tree bounds one peek with a
    :class:`~behaviours.timeout.ClockTimeout` and goes on to navigate whatever it returns.
    Commands no translation: ``drive(0, w)`` and ``stop()`` only; stops when preempted.
    ``peek_start``/``peek_end`` events carry the target id and heading.

    The single cone's position is its gate track's real cone (``gate_tracks``); with ``fusion:
    seed`` (no tracks), the target's point stands in for it.

    Blackboard:
        reads: ``current_target``, ``pose``, ``camera_coverage``, ``gate_tracks``
        writes: none
    """

    NAME = "peek for partner"
    READS = ("current_target", "pose", "camera_coverage", "gate_tracks")

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.camera = camera_from(self.config.peek)
        self.peeks: dict[int, int] = {}  # target_id -> peeks started
        self.peeked_at: dict[int, Point2D] = {}  # target_id -> where its last peek stood
        self.active: Optional[int] = None  # the target peeked for, None when not peeking
        self.heading = 0.0
        self._cells = 0
        self.turning = False
        self.returning = False
        self.start_heading = 0.0
        self.pause_started = 0.0
        self.w = 0.0
        self.last_t = 0.0

    def initialise(self) -> None:
        self.active = None
        self.w = 0.0
        self.last_t = self.now()

    def update(self) -> Status:
        cfg = self.config.peek
        now = self.now()
        dt, self.last_t = now - self.last_t, now
        if self.active is None:
            return self._start() if self._wanted() else Status.SUCCESS
        estimate = self.bb.pose
        if estimate is None:
            self.feedback_message = "no pose estimate"
            return Status.FAILURE
        if self.turning:
            if self._turn_towards(self.heading, dt):
                return Status.RUNNING
            self.turning = False
            self.pause_started = now
        if not self.returning:
            self.robot.stop()
            self.w = 0.0
            if now - self.pause_started < cfg.pause_s:
                self.feedback_message = "look"
                return Status.RUNNING
            self.returning = True
        if self._turn_towards(self.start_heading, dt):
            return Status.RUNNING
        self.robot.stop()
        self.w = 0.0
        return Status.SUCCESS

    def _turn_towards(self, heading: float, dt: float) -> bool:
        """One step of the turn in place to ``heading`` (rad, map frame); False once there."""
        cfg = self.config.peek
        error = wrap_angle(heading - self.bb.pose.pose.yaw)
        if abs(error) <= math.radians(cfg.heading_tolerance_deg):
            return False
        self.w = turn_rate(error, self.w, dt, cfg.turn_rate_rad_s, cfg.angular_accel_rad_s2)
        self.robot.drive(0.0, self.w)
        self.feedback_message = f"turn, {math.degrees(error):.0f} deg to go"
        return True

    def candidates(self, target: Target) -> Optional[PartnerCells]:
        """The candidate partner cells of the single-cone ``target`` (None: nothing to judge on)."""
        cfg = self.config.peek
        coverage, estimate = self.bb.camera_coverage, self.bb.pose
        if coverage is None or estimate is None:
            return None
        cone = self._cone(target)
        return partner_cells(coverage, estimate.pose, cone, (target.point, Point2D(target.goal.x, target.goal.y)),
                             self.camera, cfg.partner_min_m, cfg.partner_max_m, cfg.pass_radius_m + cfg.sweep_margin_m)

    def _cone(self, target: Target) -> Point2D:
        for track in self.bb.gate_tracks:
            if track.track_id == target.target_id and track.cones:
                return Point2D(track.cones[0].x, track.cones[0].y)
        return target.point

    def _wanted(self) -> bool:
        cfg = self.config.peek
        target = self.bb.current_target
        if not cfg.enabled or target is None or not target.single_cone:
            return False
        if self.peeks.get(target.target_id, 0) >= cfg.max_peeks:
            return False
        last, estimate = self.peeked_at.get(target.target_id), self.bb.pose
        if last is not None and estimate is not None and last.distance_to(estimate.pose) < cfg.min_travel_m:
            return False
        cells = self.candidates(target)
        if cells is None or cells.count < max(1, cfg.min_cells):
            return False
        estimate = self.bb.pose
        half_view = max(self.camera.half_fov - math.radians(cfg.view_margin_deg), 0.0)
        self.heading = peek_heading(cells, estimate.pose.yaw, half_view)
        self._cells = cells.count
        return True

    def _start(self) -> Status:
        target = self.bb.current_target
        self.active = target.target_id
        self.peeks[target.target_id] = self.peeks.get(target.target_id, 0) + 1
        self.turning = True
        self.returning = False
        self.w = 0.0
        self.robot.stop()
        pose = self.bb.pose.pose
        yaw = pose.yaw
        self.start_heading = yaw
        self.peeked_at[target.target_id] = Point2D(pose.x, pose.y)
        self.context.event("peek_start", target_id=target.target_id, heading=round(self.heading, 3),
                           turn=round(wrap_angle(self.heading - yaw), 3), cells=self._cells,
                           peek=self.peeks[target.target_id])
        self.feedback_message = f"peek {self.peeks[target.target_id]} for target {target.target_id}"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if self.active is None:
            return  # nothing was started: the drive that follows keeps its command
        self.robot.stop()
        self.w = 0.0
        self.context.event("peek_end", target_id=self.active, heading=round(self.heading, 3),
                           status=new_status.name)
        self.active = None
