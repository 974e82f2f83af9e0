"""relocalize: re-initialise localization (locally first when the prior is trusted) and move so
that it converges."""
from __future__ import annotations

import math
from enum import Enum
from typing import Optional

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.recovery import backup_room, known_cones, straight_room
from behaviours.robot import CallStatus, Manoeuvres, ServiceCall
from localization.health import HEALTH_THRESHOLD
from localization.se2 import between, compose
from planning.geometry import Pose2D, wrap_angle
from planning.rules import Cone


class Phase(Enum):
    """Where :class:`Relocalize` stands: idle -> request (the relocalization service) -> move
    (the manoeuvre) -> pause (let the filter settle) -> request again, or gave_up."""

    IDLE = "idle"
    REQUEST = "request"
    MOVE = "move"
    PAUSE = "pause"
    GAVE_UP = "gave_up"


class AttemptKind(str, Enum):
    """Which re-initialisation an attempt asks for (see :class:`Relocalize`)."""

    LOCAL = "local"      # around the prior, wide
    RETRY = "retry"      # around a healthy current estimate near the prior, narrow
    GLOBAL = "global"    # over the whole map

    def __str__(self) -> str:
        return self.value


class Relocalize(MissionBehaviour):
    """relocalize -- re-initialise localization, a manoeuvre, a pause; until health is back,
    bounded by ``max_attempts`` and ``time_limit_s``.

    One attempt: ask the backend for a re-initialisation (bounded by ``request_timeout_s``),
    then the seed's manoeuvre -- a circle of radius ``circle_radius_m`` at
    ``circle_speed_m_s`` (one full turn) where the scan shows room for it and no known cone
    is within ``cone_clear_m`` (the circle would pass it; "known" includes the
    ``recent_cones`` of the last ``recent_cones_s``, held in the odometry frame: a kidnap request
    forgets the map's cones, and a silent one may be a false alarm right beside a gate),
    otherwise one turn in place -- then
    stand still for ``pause_fraction`` of the circle's time to look for cones. A global attempt
    after a failed one drives a **leg** instead where the backend has
    :class:`~behaviours.robot.Manoeuvres`: a circle of 0.2 m shows a look-alike place (a
    corridor and its twin, which a global match cannot tell apart) nothing new, a few metres
    do. The leg turns in place to the freest heading of the scan (``free_m``; after a leg,
    the headings ahead first, so that legs do not shuttle), then drives straight at most
    ``leg_m``, ``leg_wall_margin_m`` short of the scan's hits and ``leg_cone_margin_m`` short of
    any cone it would pass (:func:`~behaviours.recovery.straight_room`: the cones the tree knows,
    the recent cones and those of the pending camera observations, placed with the estimate); while it drives,
    a cone seen in the last ``leg_fresh_s`` that the rest of the leg would pass stops it there.
    The behavior server's collision check stops it short of anything sensed (then it backs off
    ``leg_back_off_m``, passing no cone: a person coming the other way; the next leg goes another
    way where there is one), and it ends once
    localization has been back for ``settle_s`` (every metre moves the robot off its route). Less than
    ``leg_min_m`` of room: the circle. Which re-initialisation (:class:`AttemptKind`):

    * a loss of health with no sensed kidnap (``kidnap_sensed`` False) and not within
      ``recheck_window_s`` of the last success has a trusted *prior*, the estimate when the
      branch started: the first attempt is **local**, around it with ``local_std_xy_m`` /
      ``local_std_yaw_rad``; the second, when the current estimate is healthy and within
      ``trusted_prior_m`` of the prior, a **retry** around that estimate (``retry_std_*``),
      so that a good estimate is not thrown away; any later one **global**. An attempt around
      a pose whose health is still below the threshold after ``local_check_s`` gives way to
      the next attempt at once;
    * a sensed kidnap, or a loss soon after a relocalization (health contradicting it): every
      attempt is **global** (the backend commits to an unambiguous hypothesis only).

    SUCCESS when localization is back (not ``lost``) for ``settle_s`` at the end of an
    attempt: ``relocalization_done`` is written, which releases the latch, and, when legs drove
    the robot more than ``return_min_m`` from where the branch began (by the odometry of the
    estimate: the landing pose of a kidnap, whose route the mission must complete, SPEC 1),
    ``return_pose`` with that place in the map frame. When the attempts
    or the time run out the behaviour writes ``relocalization_failed`` (the mission ends with
    reason ``localization_lost`` instead of driving blind) and holds the robot still.

    Blackboard:
        reads: ``lost``, ``clearance_m``, ``free_m``, ``pose``, ``kidnap_sensed``, ``gate_tracks``,
        ``known_cones``, ``known_gates``, ``observations``, ``obstacle_cones``, ``recent_cones``
        writes: ``relocalization_done``, ``relocalization_failed``, ``return_pose``
    """

    NAME = "relocalize"
    READS = ("lost", "clearance_m", "free_m", "pose", "kidnap_sensed", "gate_tracks", "known_cones",
             "known_gates", "observations", "obstacle_cones", "recent_cones")
    WRITES = ("relocalization_done", "relocalization_failed", "return_pose")

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.begin_odom: Optional[Pose2D] = None  # odometry where the branch began
        self.legs = 0  # leg drives started in this branch
        self.blocked_yaw: Optional[float] = None  # map heading of the last leg stopped by a collision ahead
        self.attempt = 0
        self.phase = Phase.IDLE
        self.phase_end = 0.0
        self.call: Optional[ServiceCall] = None
        self.good_since: Optional[float] = None
        self.started = 0.0
        self.mode = "circle"
        self.prior = None
        self.kind = AttemptKind.GLOBAL
        self.attempt_started = 0.0
        self.leg: Optional[tuple[float, float]] = None  # (turn rad, distance m) of the leg
        self.leg_call: Optional[ServiceCall] = None
        self.leg_step = ""  # "turn" | "drive"
        self.leg_origin = None  # the estimate where the drive began
        self.last_mode = ""

    # -- manoeuvre geometry ----------------------------------------------------------
    def room_for_circle(self) -> bool:
        """Whether the scan shows room for the circle and no known or recently seen cone is
        within ``cone_clear_m`` of the estimate (the circle would pass it, on either side)."""
        cfg = self.config.relocalize
        needed = 2.0 * cfg.circle_radius_m + cfg.robot_radius_m + cfg.room_margin_m
        clearance = self.bb.clearance_m
        return clearance is not None and clearance >= needed and not self.cone_near(cfg.cone_clear_m)

    def cone_near(self, reach_m: float) -> bool:
        """Whether a cone known in the map frame (the gate tracks' cones, the seed fusion's
        known cones) or one of the ``recent_cones`` lies within ``reach_m`` of the estimated
        position."""
        estimate = self.bb.pose
        if estimate is None:
            return False
        p = estimate.pose
        cones = ([c for track in self.bb.gate_tracks for c in track.cones] + list(self.bb.known_cones)
                 + list(self.bb.obstacle_cones) + self.recent_cones())
        return any(math.hypot(c.x - p.x, c.y - p.y) <= reach_m for c in cones)

    def recent_cones(self) -> list[Cone]:
        """The ``recent_cones`` seen within ``recent_cones_s`` (odometry frame), placed in the map
        frame with the estimate and odometry now: where they are relative to the robot, whatever
        the estimate has jumped to since; [] without odometry."""
        estimate = self.bb.pose
        if estimate is None or estimate.odom is None:
            return []
        horizon = self.now() - self.config.relocalize.recent_cones_s
        out = []
        for c in self.bb.recent_cones:
            if c.stamp >= horizon:
                at = compose(estimate.pose, between(estimate.odom, Pose2D(c.x, c.y, 0.0)))
                out.append(Cone(at.x, at.y, c.colour))
        return out

    def cones_passed_by(self, heading: float, distance_m: float, seen_since: float = -math.inf) -> float:
        """:func:`straight_room` from the estimate along map heading ``heading`` (m, at most
        ``distance_m``) past every cone known to the tree, the :meth:`recent_cones` and every real
        cone of the pending observations stamped at or after ``seen_since`` (map frame, placed
        with the estimate)."""
        cfg = self.config.relocalize
        cones = (known_cones(self.bb.gate_tracks, self.bb.known_cones, self.bb.known_gates)
                 + list(self.bb.obstacle_cones) + self.recent_cones())
        for obs in self.bb.observations:
            if obs.stamp >= seen_since:
                cones += [Cone(c.x, c.y, c.colour) for c in (obs.left, obs.right) if not c.virtual]
        return straight_room(self.bb.pose.pose, heading, distance_m, cones, cfg.leg_cone_margin_m)

    def leg_blocked(self) -> bool:
        """While the leg drives: a cone seen in the last ``leg_fresh_s`` that the rest of the leg
        (the planned distance less the distance the estimate moved) would pass."""
        cfg = self.config.relocalize
        estimate = self.bb.pose
        if self.leg_step != "drive" or estimate is None or self.leg_origin is None:
            return False
        left = self.leg[1] - estimate.pose.distance_to(self.leg_origin)
        if left <= 0.0:
            return False
        room = self.cones_passed_by(estimate.pose.yaw, left, seen_since=self.now() - cfg.leg_fresh_s)
        return room < left - 1e-6

    def choose_leg(self) -> Optional[tuple[float, float]]:
        """(turn in place rad, distance m) of the leg, or None: no Manoeuvres, no scan, no
        estimate, or less than ``leg_min_m`` of room on every heading."""
        cfg = self.config.relocalize
        free = self.bb.free_m
        if not isinstance(self.robot, Manoeuvres) or not free or self.bb.pose is None or cfg.leg_m <= 0.0:
            return None
        yaw = self.bb.pose.pose.yaw
        options = []
        for k, f in enumerate(free):
            turn = wrap_angle(2.0 * math.pi * k / len(free))
            room = min(cfg.leg_m, f - cfg.robot_radius_m - cfg.leg_wall_margin_m)
            if room >= cfg.leg_min_m:
                room = min(room, self.cones_passed_by(yaw + turn, room))
            if room >= cfg.leg_min_m:
                options.append((room, -abs(turn), turn))
        if self.blocked_yaw is not None:  # the last leg met something coming: another way first
            clear = [o for o in options if abs(wrap_angle(yaw + o[2] - self.blocked_yaw)) > math.pi / 3.0]
            options = clear or options
        elif self.last_mode == "leg":  # go on rather than back: the body's +x is the last leg's heading
            ahead = [o for o in options if abs(o[2]) <= math.pi / 2.0 + 1e-9]
            options = ahead or options
        if not options:
            return None
        room, _, turn = max(options)
        return turn, room

    def manoeuvre_time(self) -> float:
        """Planned duration (s) of the manoeuvre: the circle, the turn, or the leg."""
        cfg = self.config.relocalize
        if self.mode == "circle":
            return 2.0 * math.pi * cfg.circle_radius_m / max(cfg.circle_speed_m_s, 1e-6)
        if self.mode == "leg" and self.leg is not None:
            return abs(self.leg[0]) / max(cfg.turn_rate_rad_s, 1e-6) + self.leg[1] / max(cfg.leg_speed_m_s, 1e-6)
        return 2.0 * math.pi / max(cfg.turn_rate_rad_s, 1e-6)

    def pause_time(self) -> float:
        """Standing still after the manoeuvre (s): ``pause_fraction`` of the circle's time, or of
        the turn's when there was no room for a circle."""
        cfg = self.config.relocalize
        circle = 2.0 * math.pi * cfg.circle_radius_m / max(cfg.circle_speed_m_s, 1e-6)
        return cfg.pause_fraction * (self.manoeuvre_time() if self.mode == "turn" else circle)

    def command(self) -> None:
        cfg = self.config.relocalize
        if self.mode == "circle":
            v = cfg.circle_speed_m_s
            self.robot.drive(v, v / max(cfg.circle_radius_m, 1e-6))
        else:
            self.robot.drive(0.0, cfg.turn_rate_rad_s)

    # -- life cycle -------------------------------------------------------------------
    def initialise(self) -> None:
        cfg = self.config.relocalize
        self.attempt = 0
        self.legs = 0
        self.blocked_yaw = None
        self.started = self.now()
        pose = self.bb.pose
        self.begin_odom = None if pose is None else pose.odom
        recent = self.started - self.bb.relocalization_done <= cfg.recheck_window_s
        trusted = pose is not None and not self.bb.kidnap_sensed and not recent
        self.prior = pose.pose if trusted else None
        why = "sensed kidnap" if self.bb.kidnap_sensed else ("recheck" if recent else "health")
        prior = None if self.prior is None else [round(self.prior.x, 4), round(self.prior.y, 4), round(self.prior.yaw, 5)]
        self.context.event("relocalize_start", why=why, prior=prior)
        self._start_attempt()

    def _choose(self):
        """(kind, around, std_xy, std_yaw) of the next attempt (see the class doc)."""
        cfg = self.config.relocalize
        if self.prior is not None and self.attempt == 1:
            return AttemptKind.LOCAL, self.prior, cfg.local_std_xy_m, cfg.local_std_yaw_rad
        pose = self.bb.pose
        if (self.prior is not None and self.attempt == 2 and pose is not None
                and pose.health >= HEALTH_THRESHOLD and pose.pose.distance_to(self.prior) <= cfg.trusted_prior_m):
            return AttemptKind.RETRY, pose.pose, cfg.retry_std_xy_m, cfg.retry_std_yaw_rad
        return AttemptKind.GLOBAL, None, 0.5, 0.5

    def _start_attempt(self) -> None:
        self.attempt += 1
        self.robot.stop()
        self.good_since = None
        self.attempt_started = self.now()
        self.kind, around, std_xy, std_yaw = self._choose()
        try:
            self.call = self.robot.request_relocalization(around, std_xy, std_yaw)
        except Exception as err:  # a failing service is logged; the manoeuvre still helps
            self.call = None
            self.logger.warning(f"relocalization request raised: {err}")
            self.context.event("service_failed", service="relocalization", error=str(err))
        self.phase = Phase.REQUEST
        self.phase_end = self.now() + self.config.relocalize.request_timeout_s

    def _local_failed(self, now: float) -> bool:
        """An attempt around a pose whose health is still bad ``local_check_s`` after it began."""
        if self.kind is AttemptKind.GLOBAL or now - self.attempt_started < self.config.relocalize.local_check_s:
            return False
        pose = self.bb.pose
        return pose is None or pose.health < HEALTH_THRESHOLD

    def _give_up(self) -> Status:
        self.phase = Phase.GAVE_UP
        self.bb.relocalization_failed = True
        self.context.event("localization_lost", attempts=self.attempt)
        self.feedback_message = "gave up: localization lost"
        self.robot.stop()
        return Status.RUNNING

    def _begin_motion(self) -> None:
        self.leg = self.choose_leg() if self.kind is AttemptKind.GLOBAL and self.attempt >= 2 else None
        self.mode = "leg" if self.leg is not None else ("circle" if self.room_for_circle() else "turn")
        self.last_mode = self.mode
        self.phase = Phase.MOVE
        # the leg's calls carry their own allowances; this bound is a backstop
        slack = 10.0 if self.mode == "leg" else 0.0
        self.phase_end = self.now() + self.manoeuvre_time() + slack
        extra = {}
        if self.leg is not None:
            extra = {"turn_rad": round(self.leg[0], 4), "distance_m": round(self.leg[1], 3)}
            self._leg_call("turn" if abs(self.leg[0]) > 1e-3 else "drive")
        self.context.event("relocalize_manoeuvre", mode=self.mode, attempt=self.attempt, kind=str(self.kind),
                           **extra)

    def _leg_call(self, step: str) -> None:
        """Start the leg's turn or its drive on the behavior server."""
        cfg = self.config.relocalize
        turn, distance = self.leg
        self.leg_step = step
        self.leg_origin = None if self.bb.pose is None else self.bb.pose.pose
        allowance = (abs(turn) / max(cfg.turn_rate_rad_s, 1e-6) if step == "turn"
                     else distance / max(cfg.leg_speed_m_s, 1e-6)) + 5.0
        try:
            if step == "turn":
                self.leg_call = self.robot.spin(turn, allowance)
            else:
                self.legs += 1
                self.leg_call = self.robot.drive_on_heading(distance, cfg.leg_speed_m_s, allowance)
        except Exception as err:  # a failing behavior server is logged; the leg ends there
            self.leg_call = None
            self.context.event("service_failed", service=f"relocalize leg {step}", error=str(err))

    def _leg_running(self) -> bool:
        """Advance the leg: turn, then drive; False once it is over (done, failed or cut short)."""
        call = self.leg_call
        if call is None:
            return False
        if not call.done:
            good = self.good_since is not None and self.now() - self.good_since >= self.config.relocalize.settle_s
            if good:  # localized again: no more motion than it took (a leg moves the robot off its route)
                self.robot.stop()
                self.context.event("relocalize_leg_stopped", step=self.leg_step, error="localized")
                return False
            if self.leg_blocked():
                self.robot.stop()  # ends the manoeuvre
                self.context.event("relocalize_leg_stopped", step=self.leg_step, error="a cone ahead")
                return False
            return True
        if call.status is CallStatus.FAILED:
            self.context.event("relocalize_leg_stopped", step=self.leg_step, error=call.error)
            if self.leg_step == "drive" and "collision" in call.error:
                return self._back_off()
        if self.leg_step == "turn" and call.status is CallStatus.SUCCEEDED:
            self._leg_call("drive")
            return self.leg_call is not None
        return False

    def _back_off(self) -> bool:
        """Back up at most ``leg_back_off_m`` (passing no known cone) after the behavior server
        stopped the leg for a collision ahead; False when there is no room or no server."""
        cfg = self.config.relocalize
        estimate = self.bb.pose
        if estimate is None:
            return False
        cones = known_cones(self.bb.gate_tracks, self.bb.known_cones, self.bb.known_gates) + list(self.bb.obstacle_cones)
        room = backup_room(estimate.pose, cfg.leg_back_off_m, cones, cfg.leg_cone_margin_m)
        if room < 0.1:
            return False
        self.leg_step = "back off"
        self.blocked_yaw = estimate.pose.yaw
        try:
            self.leg_call = self.robot.back_up(room, 0.15, room / 0.15 + 5.0)
        except Exception as err:  # a failing behavior server is logged; the leg ends there
            self.leg_call = None
            self.context.event("service_failed", service="relocalize back off", error=str(err))
            return False
        self.context.event("relocalize_back_off", distance_m=round(room, 3))
        return True

    def update(self) -> Status:
        cfg = self.config.relocalize
        now = self.now()
        if self.phase is Phase.GAVE_UP:
            self.robot.stop()
            return Status.RUNNING
        if not self.bb.lost:
            self.good_since = now if self.good_since is None else self.good_since
        else:
            self.good_since = None
        if now - self.started >= cfg.time_limit_s and self.good_since is None:
            return self._give_up()
        if self.phase in (Phase.MOVE, Phase.PAUSE) and self.bb.lost and self._local_failed(now):
            self.context.event("relocalize_local_failed", attempt=self.attempt, kind=str(self.kind))
            if self.attempt >= cfg.max_attempts:
                return self._give_up()
            self._start_attempt()
            return Status.RUNNING
        if self.phase is Phase.REQUEST:
            if self.call is None or self.call.done or now >= self.phase_end:
                if self.call is not None and not self.call.done:
                    self.logger.warning("relocalization request: no answer in time, manoeuvring anyway")
                    self.context.event("service_timeout", service="relocalization")
                elif self.call is not None and self.call.error:
                    self.context.event("service_failed", service="relocalization", error=self.call.error)
                self._begin_motion()
            else:
                self.robot.stop()
                self.feedback_message = "waiting for the relocalization service"
                return Status.RUNNING
        if self.phase is Phase.MOVE:
            moving = self._leg_running() if self.mode == "leg" else True
            if moving and now < self.phase_end:
                if self.mode != "leg":
                    self.command()
                self.feedback_message = f"attempt {self.attempt}: {self.mode}"
                return Status.RUNNING
            self.robot.stop()
            self.leg_call = None
            self.phase = Phase.PAUSE
            self.phase_end = now + self.pause_time()
        if self.phase is Phase.PAUSE:
            self.robot.stop()
            if now < self.phase_end:
                self.feedback_message = f"attempt {self.attempt}: looking around"
                return Status.RUNNING
            settled = self.good_since is not None and now - self.good_since >= cfg.settle_s
            if settled:
                self.bb.relocalization_done = now
                self.bb.return_pose = self._return_pose(now)
                self.context.event("relocalized", attempts=self.attempt, duration_s=round(now - self.started, 3))
                self.feedback_message = f"localized after {self.attempt} attempt(s)"
                return Status.SUCCESS
            if self.attempt >= cfg.max_attempts or now - self.started >= cfg.time_limit_s:
                return self._give_up()
            self._start_attempt()
        return Status.RUNNING

    def _return_pose(self, now: float) -> Optional[tuple]:
        """(now, where the branch began in the map frame) when its legs moved the robot more than
        ``return_min_m`` from there: the estimate now composed with the odometry from now back to
        the beginning; None otherwise or without odometry."""
        est = self.bb.pose
        if not self.legs or est is None or est.odom is None or self.begin_odom is None:
            return None
        back = compose(est.pose, between(est.odom, self.begin_odom))
        moved = est.pose.distance_to(back)
        if moved <= self.config.relocalize.return_min_m:
            return None
        self.context.event("return_pose", x=round(back.x, 3), y=round(back.y, 3), yaw=round(back.yaw, 4),
                           moved_m=round(moved, 3))
        return (now, back)

    def terminate(self, new_status: Status) -> None:
        if new_status != Status.RUNNING:
            self.robot.stop()

