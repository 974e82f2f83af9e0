"""The simulated behavior server (the port's Manoeuvres): spin, back up, wait; collision
stop, time allowance, ended early by drive() and by a goal."""
from __future__ import annotations

import math

import pytest

from behaviours.robot import CallStatus, Manoeuvres
from mission.scenario import Obstacle
from tests.sim.worlds import backend, room, run_until, scenario


def done(call):
    return lambda b: call.done


def test_the_simulator_offers_manoeuvres():
    assert isinstance(backend(), Manoeuvres)


def test_spin_turns_by_the_relative_angle_in_place():
    b = backend(sc=scenario(start=(5.0, 3.0, 0.5)))
    call = b.spin(math.pi / 2)
    assert run_until(b, done(call), 10.0)
    assert call.status is CallStatus.SUCCEEDED
    assert b.true_pose.yaw == pytest.approx(0.5 + math.pi / 2, abs=0.05)
    assert math.hypot(b.true_pose.x - 5.0, b.true_pose.y - 3.0) < 1e-6
    call = b.spin(-1.0)
    assert run_until(b, done(call), 20.0) and call.status is CallStatus.SUCCEEDED
    assert b.true_pose.yaw == pytest.approx(0.5 + math.pi / 2 - 1.0, abs=0.05)


def test_back_up_drives_the_distance_backwards():
    b = backend(sc=scenario(start=(5.0, 3.0, 0.0)))
    call = b.back_up(0.3, 0.15)
    assert run_until(b, done(call), 10.0)
    assert call.status is CallStatus.SUCCEEDED
    assert b.true_pose.x == pytest.approx(4.7, abs=0.02)
    assert b.velocity[0] <= 0.0
    events = [e["type"] for e in b.drain_events()]
    assert "manoeuvre" in events and "manoeuvre_result" in events


def test_back_up_stops_short_of_a_wall_behind_with_collision_ahead():
    b = backend(grid=room(walls=[(4.0, 0.0, 4.3, 6.0)]), sc=scenario(start=(4.75, 3.0, 0.0)))
    for _ in range(3):
        b.step()  # a scan first
    call = b.back_up(0.5, 0.15)
    assert run_until(b, done(call), 10.0)
    assert call.status is CallStatus.FAILED and call.error == "collision ahead"
    assert b.contacts == 0 and b.true_pose.x > 4.3 + 0.17


def test_back_up_time_allowance_and_early_end():
    b = backend(sc=scenario(start=(5.0, 3.0, 0.0)))
    call = b.back_up(2.0, 0.1, time_allowance_s=1.0)
    assert run_until(b, done(call), 5.0)
    assert call.status is CallStatus.FAILED and call.error == "timeout"
    call = b.spin(3.0)
    b.step()
    b.stop()
    assert call.status is CallStatus.FAILED and "velocity command" in call.error
    call = b.wait(5.0)
    b.step()
    gid = b.navigate_to(b.true_pose)
    assert call.status is CallStatus.FAILED and "navigation goal" in call.error
    assert b.goal_state(gid).status.value in ("pending", "active", "succeeded")


def test_wait_stands_still():
    b = backend(sc=scenario(start=(5.0, 3.0, 0.0)))
    call = b.wait(1.0)
    assert run_until(b, done(call), 3.0) and call.status is CallStatus.SUCCEEDED
    assert b.true_pose.x == 5.0


def test_back_up_never_drives_into_a_person_behind():
    person = Obstacle(circle=(4.2, 3.0, 0.25), path=((4.1, 3.0),), speed=0.05)
    b = backend(sc=scenario(start=(4.9, 3.0, 0.0), obstacles=[person]))
    for _ in range(4):
        b.step()
    call = b.back_up(0.5, 0.15)
    assert run_until(b, done(call), 10.0)
    assert call.status is CallStatus.FAILED and b.contacts == 0
