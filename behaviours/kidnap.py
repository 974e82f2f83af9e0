"""handle kidnap: the kidnap guard's action, for a lift (sensed) or a silent kidnap (lost).

Navigation is cancelled by preemption: the guard is the highest branch, so the running
lower branch is invalidated in the same tick and its ``terminate()`` cancels its goal or
stops the base. This behaviour then stops the base, asks the queue owner to drop the
observations (they were seen from a pose that is now wrong) and posts a relocalization
request. It stays RUNNING while the robot is lifted; a silent kidnap is handed to the
relocalize branch on the next tick, when the latch is set (no waiting for a lift that
never comes).
"""
from __future__ import annotations

from py_trees.common import Status

from behaviours.base import MissionBehaviour


class HandleKidnap(MissionBehaviour):
    """handle kidnap -- stop, drop the observations, request relocalization (see the module doc).

    RUNNING while the robot is lifted and until a higher branch takes over.

    Blackboard:
        reads: ``kidnapped``
        writes: ``relocalization_request``, ``observation_clear_request``, ``kidnap_sensed``
    """

    NAME = "handle kidnap"
    READS = ("kidnapped",)
    WRITES = ("relocalization_request", "observation_clear_request", "kidnap_sensed")

    def initialise(self) -> None:
        now = self.now()
        self.robot.stop()
        self.bb.observation_clear_request = now
        self.bb.relocalization_request = now
        self.bb.kidnap_sensed = bool(self.bb.kidnapped)
        kind = "sensed" if self.bb.kidnapped else "silent"
        self.feedback_message = f"{kind} kidnap: stopped, relocalization requested"
        self.context.event("kidnap_detected", kind=kind)

    def update(self) -> Status:
        self.robot.stop()
        self.feedback_message = "lifted: waiting to be placed down" if self.bb.kidnapped else "relocalizing next"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID:
            self.context.event("placed_down")
