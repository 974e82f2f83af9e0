"""An rclpy ActionClient safe to use from any thread.

rclpy's ActionClient sends a request and only then files the future under the request's
sequence number; a multi-threaded executor can take the answer in between, finds no future
for it ("Ignoring unexpected ... response") and the future never completes (ros2/rclpy issue
1123; fixed upstream in late 2025, not in every distribution's rclpy). A goal whose acceptance
or result is lost that way fails only at its timeout. Here each request and the executor's
take share one lock, so an answer is taken only after its future is filed. Where rclpy already
locks, this lock is merely redundant.
"""
from __future__ import annotations

import threading

from rclpy.action import ActionClient


class LockedActionClient(ActionClient):
    """ActionClient whose goal, cancel and result requests cannot race the executor's take."""

    def __init__(self, *args, **kwargs):
        self._request_lock = threading.RLock()
        super().__init__(*args, **kwargs)

    def take_data(self):
        with self._request_lock:
            return super().take_data()

    def send_goal_async(self, goal, feedback_callback=None, goal_uuid=None):
        with self._request_lock:
            return super().send_goal_async(goal, feedback_callback=feedback_callback,
                                           goal_uuid=goal_uuid)

    def _cancel_goal_async(self, goal_handle):
        with self._request_lock:
            return super()._cancel_goal_async(goal_handle)

    def _get_result_async(self, goal_handle):
        with self._request_lock:
            return super()._get_result_async(goal_handle)
