"""relocalize: re-initialise localization and move so that it converges."""
from __future__ import annotations

import math
from enum import Enum
from typing import Optional

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.robot import ServiceCall


class Phase(Enum):
    """Where :class:`Relocalize` stands: idle -> request (the relocalization service) -> move
    (the manoeuvre) -> pause (let the filter settle) -> request again, or gave_up."""

    IDLE = "idle"
    REQUEST = "request"
    MOVE = "move"
    PAUSE = "pause"
    GAVE_UP = "gave_up"


class Relocalize(MissionBehaviour):
    """relocalize -- global re-initialisation, a manoeuvre, a pause; up to ``max_attempts``.

    One attempt: ask the backend for a global re-initialisation (bounded by
    ``request_timeout_s``), then the seed's manoeuvre -- a circle of radius
    ``circle_radius_m`` at ``circle_speed_m_s`` (one full turn) where the scan shows room
    for it, otherwise one turn in place -- then stand still for ``pause_fraction`` of the
    manoeuvre's time to look for cones. SUCCESS when localization health is back (not
    ``lost``) for ``settle_s`` at the end of an attempt: ``relocalization_done`` is written,
    which releases the latch. After ``max_attempts`` failed attempts the behaviour writes
    ``relocalization_failed`` (the mission ends with reason ``localization_lost`` instead of
    driving blind) and holds the robot still.

    Blackboard:
        reads: ``lost``, ``clearance_m``
        writes: ``relocalization_done``, ``relocalization_failed``
    """

    NAME = "relocalize"
    READS = ("lost", "clearance_m")
    WRITES = ("relocalization_done", "relocalization_failed")

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.attempt = 0
        self.phase = Phase.IDLE
        self.phase_end = 0.0
        self.call: Optional[ServiceCall] = None
        self.good_since: Optional[float] = None
        self.started = 0.0
        self.mode = "circle"

    # -- manoeuvre geometry ----------------------------------------------------------
    def room_for_circle(self) -> bool:
        cfg = self.config.relocalize
        needed = 2.0 * cfg.circle_radius_m + cfg.robot_radius_m + cfg.room_margin_m
        clearance = self.bb.clearance_m
        return clearance is not None and clearance >= needed

    def manoeuvre_time(self) -> float:
        cfg = self.config.relocalize
        if self.mode == "circle":
            return 2.0 * math.pi * cfg.circle_radius_m / max(cfg.circle_speed_m_s, 1e-6)
        return 2.0 * math.pi / max(cfg.turn_rate_rad_s, 1e-6)

    def command(self) -> None:
        cfg = self.config.relocalize
        if self.mode == "circle":
            v = cfg.circle_speed_m_s
            self.robot.drive(v, v / max(cfg.circle_radius_m, 1e-6))
        else:
            self.robot.drive(0.0, cfg.turn_rate_rad_s)

    # -- life cycle -------------------------------------------------------------------
    def initialise(self) -> None:
        self.attempt = 0
        self.started = self.now()
        self.context.event("relocalize_start")
        self._start_attempt()

    def _start_attempt(self) -> None:
        self.attempt += 1
        self.robot.stop()
        self.good_since = None
        try:
            self.call = self.robot.request_relocalization(None)
        except Exception as err:  # a failing service is logged; the manoeuvre still helps
            self.call = None
            self.logger.warning(f"relocalization request raised: {err}")
            self.context.event("service_failed", service="relocalization", error=str(err))
        self.phase = Phase.REQUEST
        self.phase_end = self.now() + self.config.relocalize.request_timeout_s

    def _begin_motion(self) -> None:
        self.mode = "circle" if self.room_for_circle() else "turn"
        self.phase = Phase.MOVE
        self.phase_end = self.now() + self.manoeuvre_time()
        self.context.event("relocalize_manoeuvre", mode=self.mode, attempt=self.attempt)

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
            if now < self.phase_end:
                self.command()
                self.feedback_message = f"attempt {self.attempt}: {self.mode}"
                return Status.RUNNING
            self.robot.stop()
            self.phase = Phase.PAUSE
            self.phase_end = now + cfg.pause_fraction * self.manoeuvre_time()
        if self.phase is Phase.PAUSE:
            self.robot.stop()
            if now < self.phase_end:
                self.feedback_message = f"attempt {self.attempt}: looking around"
                return Status.RUNNING
            settled = self.good_since is not None and now - self.good_since >= cfg.settle_s
            if settled:
                self.bb.relocalization_done = now
                self.context.event("relocalized", attempts=self.attempt, duration_s=round(now - self.started, 3))
                self.feedback_message = f"localized after {self.attempt} attempt(s)"
                return Status.SUCCESS
            if self.attempt >= cfg.max_attempts:
                self.phase = Phase.GAVE_UP
                self.bb.relocalization_failed = True
                self.context.event("localization_lost", attempts=self.attempt)
                self.feedback_message = "gave up: localization lost"
                return Status.RUNNING
            self._start_attempt()
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status != Status.RUNNING:
            self.robot.stop()
