"""ClockTimeout: bounds a child on the backend clock, never on wall time."""
from __future__ import annotations

import time

import py_trees
from py_trees.common import Status

from behaviours.timeout import ClockTimeout


class Forever(py_trees.behaviour.Behaviour):
    def __init__(self):
        super().__init__("forever")
        self.terminated_with = None

    def update(self):
        return Status.RUNNING

    def terminate(self, new_status):
        self.terminated_with = new_status


class Clock:
    t = 0.0

    def __call__(self):
        return self.t


def test_times_out_on_the_backend_clock_and_stops_the_child():
    clock, child = Clock(), Forever()
    node = ClockTimeout("bounded", child, 2.0, clock)
    node.tick_once()
    assert node.status == Status.RUNNING
    clock.t = 1.9
    node.tick_once()
    assert node.status == Status.RUNNING
    clock.t = 2.0
    node.tick_once()
    assert node.status == Status.FAILURE
    assert child.terminated_with == Status.INVALID


def test_wall_time_does_not_count():
    clock, child = Clock(), Forever()
    node = ClockTimeout("bounded", child, 0.01, clock)
    node.tick_once()
    time.sleep(0.05)  # wall time passes, backend time does not
    node.tick_once()
    assert node.status == Status.RUNNING


def test_child_result_passes_through_before_the_deadline():
    clock = Clock()
    node = ClockTimeout("bounded", py_trees.behaviours.Success(name="ok"), 1.0, clock)
    node.tick_once()
    assert node.status == Status.SUCCESS
