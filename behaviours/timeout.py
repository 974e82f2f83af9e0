"""A timeout decorator on the backend clock.

py_trees' own ``decorators.Timeout`` reads the monotonic wall clock, which breaks
simulated time and ``use_sim_time`` on the robot. :class:`ClockTimeout` takes the clock.
"""
from __future__ import annotations

from typing import Callable

import py_trees
from py_trees.common import Status


class ClockTimeout(py_trees.decorators.Decorator):
    """FAILURE (and the child stopped) when the child is still RUNNING ``duration`` seconds of
    ``clock`` time after it started; otherwise the child's status."""

    def __init__(self, name: str, child: py_trees.behaviour.Behaviour, duration: float,
                 clock: Callable[[], float]):
        super().__init__(name=name, child=child)
        self.duration = duration
        self.clock = clock
        self.finish_time = float("inf")

    def initialise(self) -> None:
        self.finish_time = self.clock() + self.duration

    def update(self) -> Status:
        now = self.clock()
        if self.decorated.status == Status.RUNNING and now >= self.finish_time:
            self.feedback_message = f"timed out after {self.duration:.1f} s"
            self.decorated.stop(Status.INVALID)
            return Status.FAILURE
        if self.decorated.status == Status.RUNNING:
            self.feedback_message = f"{self.finish_time - now:.1f} s left"
        return self.decorated.status
