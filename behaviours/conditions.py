"""Condition behaviours: SUCCESS when the condition holds, FAILURE otherwise; never RUNNING."""
from __future__ import annotations

from py_trees.common import Status

from behaviours.base import MissionBehaviour
from behaviours.config import FusionPolicy
from behaviours.fusion import pending_observations, track_candidates


class _Condition(MissionBehaviour):
    """SUCCESS when :meth:`check` holds, FAILURE otherwise."""

    def check(self) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def update(self) -> Status:
        return Status.SUCCESS if self.check() else Status.FAILURE


class IsKidnapped(_Condition):
    """kidnapped? -- the lift flag is set.

    Blackboard:
        reads: ``kidnapped``
        writes: none
    """

    NAME = "kidnapped?"
    READS = ("kidnapped",)

    def check(self) -> bool:
        return bool(self.bb.kidnapped)


class IsLost(_Condition):
    """lost? -- localization health is bad (a silent kidnap, a slip).

    Blackboard:
        reads: ``lost``
        writes: none
    """

    NAME = "lost?"
    READS = ("lost",)

    def check(self) -> bool:
        return bool(self.bb.lost)


class IsRelocalizationNeeded(_Condition):
    """relocalization needed? -- the latch is set.

    Blackboard:
        reads: ``relocalization_needed``
        writes: none
    """

    NAME = "relocalization needed?"
    READS = ("relocalization_needed",)

    def check(self) -> bool:
        return bool(self.bb.relocalization_needed)


class IsMissionAlive(_Condition):
    """mission alive? -- relocalization has not given up.

    Blackboard:
        reads: ``relocalization_failed``
        writes: none
    """

    NAME = "mission alive?"
    READS = ("relocalization_failed",)

    def check(self) -> bool:
        return not self.bb.relocalization_failed


class IsWaypointReady(_Condition):
    """waypoint ready? -- a target is being pursued, or (fusion ``seed``) at least
    ``min_observations`` fresh observations of a gate not yet reached or failed are queued,
    or (fusion ``tracks``) a confirmed, legal, not passed track lies ahead that was not
    reached or failed before.

    Blackboard:
        reads: ``observations``, ``gate_tracks``, ``finished_targets``, ``current_target``
        writes: none
    """

    NAME = "waypoint ready?"
    READS = ("observations", "gate_tracks", "finished_targets", "current_target")

    def check(self) -> bool:
        cfg = self.config.waypoints
        finished = self.bb.finished_targets
        target = self.bb.current_target
        if target is not None and not any(f.target_id == target.target_id for f in finished):
            return True
        if cfg.fusion == FusionPolicy.TRACKS:
            return bool(track_candidates(self.bb.gate_tracks, finished, cfg))
        pending = pending_observations(self.bb.observations, finished, cfg)
        return len(pending) >= cfg.min_observations


class IsViewAroundDue(_Condition):
    """view around due? -- enabled, and the latest finished target has had no view-around.

    Blackboard:
        reads: ``finished_targets``, ``view_around_done_for``
        writes: none
    """

    NAME = "view around due?"
    READS = ("finished_targets", "view_around_done_for")

    def check(self) -> bool:
        if not self.config.view_around.enabled or not self.bb.finished_targets:
            return False
        return self.bb.finished_targets[-1].target_id != self.bb.view_around_done_for


class IsRecoveryNeeded(_Condition):
    """recovery needed? -- a navigation goal failed (waypoint or final goal) after the latest
    recovery round, and no kidnap came since (relocalization supersedes the old failure).

    Blackboard:
        reads: ``waypoint_failed_at``, ``final_goal_failed_at``, ``recovery_done``,
            ``relocalization_request``
        writes: none
    """

    NAME = "recovery needed?"
    READS = ("waypoint_failed_at", "final_goal_failed_at", "recovery_done", "relocalization_request")

    def check(self) -> bool:
        if not self.config.recovery.enabled:
            return False
        failed = max(self.bb.waypoint_failed_at, self.bb.final_goal_failed_at)
        return failed > max(self.bb.recovery_done, self.bb.relocalization_request)
