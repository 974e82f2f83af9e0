"""LockedActionClient: an answer that comes before its request is filed is not lost.

The rig widens rclpy's window between sending a request and filing its future (a proxy of the
client handle sleeps after each send, as a preempted caller thread would). A plain ActionClient
loses the goal response in that window (the control below: the rig does reproduce the race);
the locked one completes the goal, its result and a cancel.
"""
from __future__ import annotations

import time

import pytest

from tests.ros.support import SpunContext, require_ros, wait_until

require_ros()

import rclpy  # noqa: E402
from rclpy.action import ActionClient, ActionServer, CancelResponse  # noqa: E402
from nav2_msgs.action import Wait  # noqa: E402

from mission.ros.action_client import LockedActionClient  # noqa: E402

#: seconds the rig waits between sending a request and rclpy filing its future
WINDOW_S = 1.0


class SlowSendHandle:
    """The client handle, sleeping WINDOW_S after each goal / result / cancel request."""

    SENDS = ("send_goal_request", "send_result_request", "send_cancel_request")

    def __init__(self, inner):
        self._inner = inner

    def __getattr__(self, name):
        attr = getattr(self._inner, name)
        if name not in self.SENDS:
            return attr

        def send_then_sleep(*args, **kwargs):
            seq = attr(*args, **kwargs)
            time.sleep(WINDOW_S)
            return seq
        return send_then_sleep

    def __enter__(self):
        return self._inner.__enter__()

    def __exit__(self, *exc):
        return self._inner.__exit__(*exc)


@pytest.fixture
def rig():
    """(context, client node) with a Wait server that runs until canceled when time.sec == 9."""
    ctx = SpunContext(threads=4)
    server_node = ctx.add(rclpy.create_node("wait_server", context=ctx.context))
    client_node = ctx.add(rclpy.create_node("wait_client", context=ctx.context))

    def execute(handle):
        while handle.request.time.sec == 9 and not handle.is_cancel_requested:
            time.sleep(0.02)
        if handle.is_cancel_requested:
            handle.canceled()
        else:
            handle.succeed()
        return Wait.Result()

    server = ActionServer(server_node, Wait, "wait", execute_callback=execute,
                          cancel_callback=lambda _h: CancelResponse.ACCEPT)
    ctx.start()
    try:
        yield ctx, client_node
    finally:
        server.destroy()
        ctx.close()


def _client(kind, node):
    client = kind(node, Wait, "wait")
    assert client.wait_for_server(timeout_sec=10.0)
    client._client_handle = SlowSendHandle(client._client_handle)
    return client


def test_plain_client_loses_the_answer_in_the_window(rig):
    _, node = rig
    client = _client(ActionClient, node)
    accepted = client.send_goal_async(Wait.Goal())
    assert not wait_until(lambda: accepted.done(), timeout=3.0)


def test_locked_client_gets_acceptance_result_and_cancel(rig):
    _, node = rig
    client = _client(LockedActionClient, node)
    accepted = client.send_goal_async(Wait.Goal())
    assert wait_until(lambda: accepted.done(), timeout=10.0)
    handle = accepted.result()
    assert handle.accepted
    result = handle.get_result_async()
    assert wait_until(lambda: result.done(), timeout=10.0)

    goal = Wait.Goal()
    goal.time.sec = 9  # runs until canceled
    long = client.send_goal_async(goal)
    assert wait_until(lambda: long.done(), timeout=10.0)
    canceled = long.result().cancel_goal_async()
    assert wait_until(lambda: canceled.done(), timeout=10.0)
    assert len(canceled.result().goals_canceling) == 1
