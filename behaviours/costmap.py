"""clear local costmap: one asynchronous service call.

In the tree it sits under a :class:`~behaviours.timeout.ClockTimeout` (``costmap.clear_timeout_s``
of backend time) and a ``FailureIsSuccess``: a failed or late clear is logged and the mission
goes on (a stale local costmap only costs a detour).
"""
from __future__ import annotations

from typing import Optional

from py_trees.common import Status

from behaviours.base import MissionBehaviour, MissionContext
from behaviours.robot import CallStatus, ServiceCall


class ClearLocalCostmap(MissionBehaviour):
    """clear local costmap -- RUNNING while the call is pending, SUCCESS when cleared,
    FAILURE when the service failed or raised.

    Blackboard:
        reads: none
        writes: none
    """

    NAME = "clear local costmap"

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(context, name)
        self.call: Optional[ServiceCall] = None

    def initialise(self) -> None:
        try:
            self.call = self.robot.clear_local_costmap()
        except Exception as err:  # a failing backend must not stop the mission
            self.call = None
            self.feedback_message = f"raised: {err}"
            self.logger.warning(f"clear local costmap raised: {err}")
            self.context.event("service_failed", service="clear_local_costmap", error=str(err))

    def update(self) -> Status:
        if self.call is None:
            return Status.FAILURE
        if self.call.status is CallStatus.SUCCEEDED:
            self.feedback_message = "cleared"
            return Status.SUCCESS
        if self.call.status is CallStatus.FAILED:
            self.feedback_message = f"failed: {self.call.error}"
            self.logger.warning(f"clear local costmap failed: {self.call.error}")
            self.context.event("service_failed", service="clear_local_costmap", error=self.call.error)
            return Status.FAILURE
        self.feedback_message = "waiting for the service"
        return Status.RUNNING

    def terminate(self, new_status: Status) -> None:
        if new_status == Status.INVALID and self.call is not None and not self.call.done:
            self.logger.warning("clear local costmap: no answer in time, going on")
            self.context.event("service_timeout", service="clear_local_costmap")
