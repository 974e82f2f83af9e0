"""Shared helpers of the ROS tests: the skip rule, contexts spun in threads, polling.

Import order matters: tests/ros/conftest.py has already set the loopback environment; test
modules call :func:`require_ros` before importing rclpy or any ROS message.
"""
from __future__ import annotations

import threading
import time
from typing import Callable, Optional

import pytest


def ros_skip_reason() -> str:
    """'' when rclpy and the interface packages import, else why the ROS tests skip."""
    try:
        import rclpy  # noqa: F401
    except ImportError as err:
        return (f"rclpy not importable ({err}): install the ROS 2 Jazzy wheels "
                "(ros-jazzy-rclpy[fastrtps] ...) to run the ROS tests")
    try:
        import irobot_create_msgs.msg  # noqa: F401
        import nav2_msgs.action  # noqa: F401
        import tf2_msgs.msg  # noqa: F401
    except ImportError as err:
        return (f"ROS interface packages missing ({err}): run scripts/ros_build_interfaces.sh "
                "(prefix in CONE_MISSION_ROS_IFACES)")
    return ""


def require_ros() -> None:
    """Skip the calling test module when ROS is not usable here."""
    reason = ros_skip_reason()
    if reason:
        pytest.skip(reason, allow_module_level=True)


def wait_until(pred: Callable[[], bool], timeout: float = 10.0, period: float = 0.01) -> bool:
    """Poll ``pred`` (wall clock) until true or ``timeout`` s passed; returns the last value."""
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(period)
    return bool(pred())


class SpunContext:
    """One rclpy context (one DDS participant) with a multi-threaded executor in a thread."""

    def __init__(self, threads: int = 4):
        import rclpy
        from rclpy.executors import MultiThreadedExecutor

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.executor = MultiThreadedExecutor(num_threads=threads, context=self.context)
        self.nodes = []
        self._thread: Optional[threading.Thread] = None

    def add(self, node):
        self.nodes.append(node)
        self.executor.add_node(node)
        return node

    def start(self) -> "SpunContext":
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()
        return self

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - context shut down under the executor
            pass

    def close(self) -> None:
        """Stop the executor, destroy the nodes and shut the context down (always: a context
        left alive would stay discoverable as a ghost of its nodes for the next test)."""
        import rclpy

        try:
            self.executor.shutdown(timeout_sec=5.0)
        finally:
            try:
                for node in self.nodes:
                    node.destroy_node()
            finally:
                if self.context.ok():
                    rclpy.shutdown(context=self.context)
                if self._thread is not None:
                    self._thread.join(timeout=5.0)
                self.closed_cleanly = not self.context.ok() and (
                    self._thread is None or not self._thread.is_alive())
