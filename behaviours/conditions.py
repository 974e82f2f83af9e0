"""Condition behaviours: SUCCESS when the condition holds, FAILURE otherwise; never RUNNING."""
from __future__ import annotations

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.config import FusionPolicy
from behaviours.fusion import pending_observations, track_candidates


class _Condition(MissionBehaviour):
    def check(self) -> bool:  # pragma: no cover - abstract
        raise NotImplementedError

    def update(self) -> Status:
        return Status.SUCCESS if self.check() else Status.FAILURE


class IsKidnapped(_Condition):
    """kidnapped? -- the lift flag is set. Reads ``kidnapped``."""

    READS = ("kidnapped",)

    def __init__(self, context: MissionContext, name: str = "kidnapped?"):
        super().__init__(name, context)

    def check(self) -> bool:
        return bool(self.bb.kidnapped)


class IsLost(_Condition):
    """lost? -- localization health is bad (a silent kidnap, a slip). Reads ``lost``."""

    READS = ("lost",)

    def __init__(self, context: MissionContext, name: str = "lost?"):
        super().__init__(name, context)

    def check(self) -> bool:
        return bool(self.bb.lost)


class IsRelocalizationNeeded(_Condition):
    """relocalization needed? -- the latch is set. Reads ``relocalization_needed``."""

    READS = ("relocalization_needed",)

    def __init__(self, context: MissionContext, name: str = "relocalization needed?"):
        super().__init__(name, context)

    def check(self) -> bool:
        return bool(self.bb.relocalization_needed)


class IsMissionAlive(_Condition):
    """mission alive? -- relocalization has not given up. Reads ``relocalization_failed``."""

    READS = ("relocalization_failed",)

    def __init__(self, context: MissionContext, name: str = "mission alive?"):
        super().__init__(name, context)

    def check(self) -> bool:
        return not self.bb.relocalization_failed


class IsWaypointReady(_Condition):
    """waypoint ready? -- a target is being pursued, or (fusion ``seed``) at least
    ``min_observations`` fresh observations of a gate not yet reached or failed are queued,
    or (fusion ``tracks``) a confirmed, legal, not passed track lies ahead that was not
    reached or failed before.

    Reads ``observations``, ``gate_tracks``, ``finished_targets``, ``current_target``.
    """

    READS = ("observations", "gate_tracks", "finished_targets", "current_target")

    def __init__(self, context: MissionContext, name: str = "waypoint ready?"):
        super().__init__(name, context)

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

    Reads ``finished_targets``, ``view_around_done_for``.
    """

    READS = ("finished_targets", "view_around_done_for")

    def __init__(self, context: MissionContext, name: str = "view around due?"):
        super().__init__(name, context)

    def check(self) -> bool:
        if not self.config.view_around.enabled or not self.bb.finished_targets:
            return False
        return self.bb.finished_targets[-1].target_id != self.bb.view_around_done_for
