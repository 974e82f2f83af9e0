"""What every mission behaviour shares: the robot port, the config, an event sink, the map.

Events are small dicts ``{"t": backend time s, "type": ..., ...}`` that runners write to
``events.jsonl`` (simulator) or the log (robot); behaviours never log wall time.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable, ClassVar, Iterable, Optional

import py_trees

from behaviours import blackboard
from behaviours.config import MissionConfig
from behaviours.robot import Robot

EventSink = Callable[[dict], None]


def ignore_event(event: dict) -> None:
    """The default :data:`EventSink`: drops the event."""
    return None


@dataclass
class MissionContext:
    """Shared by all behaviours of one tree: the port, the config, where events go and the
    static map (an OccupancyGrid-like grid, the one the robot localizes in; None when not
    known: the gate tracker then rejects no track for lying in a wall), and the blackboard
    namespace the tree's keys live in (one per tree: see :func:`behaviours.blackboard.reset`)."""

    robot: Robot
    config: MissionConfig
    emit: EventSink = field(default=ignore_event)
    grid: Any = None
    namespace: str = blackboard.NAMESPACE

    def event(self, type_: str, **fields: Any) -> None:
        self.emit({"t": self.robot.now(), "type": type_, **fields})


class MissionBehaviour(py_trees.behaviour.Behaviour):
    """A py_trees behaviour bound to a :class:`MissionContext` with a checked blackboard client.

    Subclasses declare, at class level, ``NAME`` (the node's default name in the tree, as
    ``cone-mission tree`` shows it; an instance may be given another with ``name=``) and
    ``READS`` / ``WRITES`` (blackboard key names): the client ``self.bb`` gets exactly that
    access (WRITE only for keys the schema gives to this behaviour's class). Each concrete
    behaviour's docstring lists the same keys in a ``Blackboard:`` section (``reads:`` and
    ``writes:`` lines, ``none`` when empty); tests/behaviours/test_docstrings.py checks that
    docstring, declarations and the ``self.bb`` accesses in the code agree.
    """

    NAME: ClassVar[str] = ""
    READS: ClassVar[tuple[str, ...]] = ()
    WRITES: ClassVar[tuple[str, ...]] = ()

    def __init__(self, context: MissionContext, name: Optional[str] = None):
        super().__init__(name=self.NAME if name is None else name)
        self.context = context
        self.robot = context.robot
        self.config = context.config
        self.bb = blackboard.attach(self, reads=self.READS, writes=self.WRITES, namespace=context.namespace)

    def now(self) -> float:
        return self.robot.now()


def statuses(nodes: Iterable[py_trees.behaviour.Behaviour]) -> dict[str, str]:
    """Map node name -> py_trees status name."""
    return {node.name: node.status.name for node in nodes}
