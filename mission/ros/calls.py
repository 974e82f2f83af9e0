"""Asynchronous service calls, action requests and one-shot publications as the port's
:class:`behaviours.robot.ServiceCall`: each waits (bounded, on the ROS clock) for its server or
subscriber, is fired once, and ends on its answer, its failure or its deadline. Nothing blocks:
the adapter's pump timer advances the queue and done-callbacks finish the calls.
"""
from __future__ import annotations

import threading
from dataclasses import dataclass
from typing import Any, Callable, List, Optional

from behaviours.robot import ServiceCall


@dataclass
class PendingCall:
    """A call waiting for its server / subscriber or for its answer.

    start: fires the request once ready; returns a future, or None for a publication (done
           once sent). ready: whether the server / subscriber is there. deadline: ROS time (s).
    on_done(result): may fail the call from the answer (e.g. an action's result status).
    """

    call: ServiceCall
    start: Callable[[], Any]
    ready: Callable[[], bool]
    deadline: float
    future: Any = None
    on_done: Optional[Callable[[Any], None]] = None


class CallQueue:
    """The calls in flight. now: the ROS clock (s); default_timeout_s: the bound of a call
    given none (waiting for the server included)."""

    def __init__(self, now: Callable[[], float], default_timeout_s: float):
        self._now = now
        self.default_timeout_s = float(default_timeout_s)
        self._lock = threading.RLock()
        self._pending: List[PendingCall] = []

    def queue(self, name: str, ready: Callable[[], bool], start: Callable[[], Any],
              timeout: Optional[float] = None,
              on_done: Optional[Callable[[Any], None]] = None) -> ServiceCall:
        now = self._now()
        call = ServiceCall(name, started=now)
        bound = self.default_timeout_s if timeout is None else float(timeout)
        p = PendingCall(call, start, ready, now + bound, on_done=on_done)
        with self._lock:
            self._pending.append(p)
        self._advance(p)
        return call

    def pump(self) -> None:
        """Start calls whose server came, time out the rest, forget the finished ones."""
        with self._lock:
            pending = list(self._pending)
        for p in pending:
            self._advance(p)
        with self._lock:
            self._pending = [p for p in self._pending if not p.call.done]

    def fail_all(self, reason: str) -> None:
        with self._lock:
            for p in self._pending:
                if not p.call.done:
                    p.call.fail(reason)
            self._pending = []

    def _advance(self, p: PendingCall) -> None:
        if p.call.done:
            return
        if p.future is None:
            if p.ready():
                p.future = p.start()
                if p.future is None:  # a topic publication: done once sent
                    p.call.succeed()
                    return
                p.future.add_done_callback(lambda f, p=p: self._on_done(p, f))
            elif self._now() >= p.deadline:
                p.call.fail("not available")
                return
        if not p.call.done and p.future is not None and self._now() >= p.deadline:
            p.future.cancel()
            p.call.fail("timeout")

    @staticmethod
    def _on_done(p: PendingCall, fut) -> None:
        if p.call.done:
            return
        try:
            res = fut.result()
        except Exception as err:  # noqa: BLE001
            p.call.fail(str(err) or type(err).__name__)
            return
        if fut.cancelled():
            p.call.fail("canceled")
            return
        if p.on_done is not None:
            p.on_done(res)
            if p.call.done:
                return
        p.call.succeed()
