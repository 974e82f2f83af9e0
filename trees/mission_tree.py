"""The mission tree: one factory that builds it from the config.

Shape (memoryless unless noted; the README shows it rendered)::

    mission (Sequence)
    ├── gather (Sequence): backend -> blackboard, always SUCCESS (the camera's coverage of
    │                          the map among it); its last step is track gates (fusion:
    │                          tracks) or share known cones (fusion: seed)
    ├── mission alive?                      relocalization has not given up
    └── priorities (Selector), highest first
        ├── kidnap guard (Sequence)         kidnap detected? -> handle kidnap (RUNNING)
        ├── relocalize (Sequence, memory)   needed? -> clear local costmap -> relocalize
        ├── recover (Sequence, memory)      needed? -> clear costmap -> wait -> back up (only
        │                                   where it passes no cone) -> spin -> round done;
        │                                   each step clock-bounded, skipped when it fails
        ├── follow waypoint (Sequence)      waypoint ready? -> select -> peek for a single cone's
        │                                   hidden partner (turn in place, clock-bounded) -> navigate
        ├── view around (Sequence)          due? -> view around (clock-bounded)
        └── final goal                      navigate to final goal: SUCCESS ends the mission

Branches above the final goal never return SUCCESS to the root: their success becomes
RUNNING for one tick (``SuccessIsRunning``) and the priorities are re-evaluated on the next.
A higher branch that becomes active invalidates the running lower one in the same tick,
whose ``terminate()`` cancels its goal or stops the base.
"""
from __future__ import annotations

from typing import Any, Optional

import py_trees
from py_trees.composites import Selector, Sequence
from py_trees.decorators import FailureIsSuccess, Inverter, SuccessIsRunning

from behaviours import blackboard
from behaviours.base import EventSink, MissionContext, ignore_event
from behaviours.conditions import (IsKidnapped, IsLost, IsMissionAlive, IsRecoveryNeeded,
                                   IsRelocalizationNeeded, IsViewAroundDue, IsWaypointReady)
from behaviours.costmap import ClearLocalCostmap
from behaviours.fusion import Fusion, SelectWaypoint, fuse_observations
from behaviours.gather import (GatherCameraCoverage, GatherKidnap, GatherLocalization, GatherObservations,
                               GatherObstacleCones, GatherScan, LatchRelocalization, SetMissionPoses,
                               ShareKnownCones, TrackGates)
from behaviours.kidnap import HandleKidnap
from behaviours.navigate import NavigateToFinalGoal, NavigateToWaypoint, ReturnToLanding
from behaviours.peek import PeekForPartner
from behaviours.recovery import BackUpIfClear, EndRecoveryRound, SpinInPlace, WaitForWay
from behaviours.relocalize import Relocalize
from behaviours.timeout import ClockTimeout
from behaviours.config import FusionPolicy, MissionConfig
from behaviours.robot import Robot
from behaviours.view_around import ViewAround

BRANCHES = ("kidnap guard", "relocalize", "recover", "follow waypoint", "view around", "final goal")


def build_root(config: MissionConfig, robot: Robot, emit: EventSink = ignore_event,
               fuse: Fusion = fuse_observations, grid: Any = None,
               namespace: str = blackboard.NAMESPACE) -> py_trees.behaviour.Behaviour:
    """Build the mission tree's root for ``config`` over ``robot``.

    ``config.waypoints.fusion`` picks the waypoint policy: ``tracks`` (gate tracker: the last
    gather step is ``track gates``) or ``seed`` (``share known cones``; ``fuse`` is the fusion
    function). ``grid``: the static map (OccupancyGrid-like) the gate tracker rejects tracks
    with (outside the map, in walls, in unknown space); None = no map checks.

    The tree's keys live in the blackboard ``namespace`` (default ``/mission``), which this
    resets (:func:`behaviours.blackboard.reset`): nothing outside it is touched, so trees in
    distinct namespaces run side by side in one process; building again in the same namespace
    replaces the tree built there before (do not tick the old one).

    To draw the structure without a backend, pass :class:`behaviours.robot.NullRobot`."""
    fusion = config.waypoints.fusion
    if fusion not in tuple(FusionPolicy):
        choices = ", ".join(p.value for p in FusionPolicy)
        raise ValueError(f"waypoints.fusion must be one of {choices}, got {fusion!r}")
    blackboard.reset(namespace)
    ctx = MissionContext(robot=robot, config=config, emit=emit, grid=grid, namespace=namespace)
    clock = robot.now

    share = TrackGates(ctx) if fusion == FusionPolicy.TRACKS else ShareKnownCones(ctx)
    gather = Sequence("gather", memory=False, children=[
        SetMissionPoses(ctx), GatherLocalization(ctx), GatherKidnap(ctx), GatherScan(ctx),
        GatherObservations(ctx), LatchRelocalization(ctx), GatherObstacleCones(ctx), GatherCameraCoverage(ctx),
        share,
    ])

    silent = Sequence("silent kidnap?", memory=False, children=[
        IsLost(ctx), Inverter("not yet relocalizing?", IsRelocalizationNeeded(ctx, name="relocalizing?")),
    ])
    kidnap_guard = Sequence("kidnap guard", memory=False, children=[
        Selector("kidnap detected?", memory=False, children=[IsKidnapped(ctx), silent]),
        HandleKidnap(ctx),
    ])

    clear = FailureIsSuccess("clear costmap, go on", ClockTimeout(
        "clear costmap timeout", ClearLocalCostmap(ctx), config.costmap.clear_timeout_s, clock))
    back = FailureIsSuccess("return, go on", ClockTimeout(
        "return timeout", ReturnToLanding(ctx), config.relocalize.return_time_s, clock))
    relocalize = SuccessIsRunning("relocalize done", Sequence("relocalize", memory=True, children=[
        IsRelocalizationNeeded(ctx), clear, Relocalize(ctx, name="relocalize manoeuvre"), back,
    ]))

    rc = config.recovery

    def step(name: str, child: py_trees.behaviour.Behaviour, limit_s: float) -> py_trees.behaviour.Behaviour:
        return FailureIsSuccess(f"{name}, go on", ClockTimeout(f"{name} timeout", child, limit_s, clock))

    recover = SuccessIsRunning("recovery done", Sequence("recover", memory=True, children=[
        IsRecoveryNeeded(ctx),
        step("recovery clear", ClearLocalCostmap(ctx, name="clear costmap (recovery)"),
             config.costmap.clear_timeout_s),
        step("wait", WaitForWay(ctx), rc.wait_s + rc.step_time_limit_s),
        step("back up", BackUpIfClear(ctx), rc.step_time_limit_s),
        step("spin", SpinInPlace(ctx), rc.step_time_limit_s),
        EndRecoveryRound(ctx),
    ]))

    follow = SuccessIsRunning("waypoint done", Sequence("follow waypoint", memory=False, children=[
        IsWaypointReady(ctx), SelectWaypoint(ctx, fuse=fuse),
        FailureIsSuccess("peek, go on", ClockTimeout("peek timeout", PeekForPartner(ctx),
                                                     config.peek.time_limit_s, clock)),
        NavigateToWaypoint(ctx),
    ]))

    view = SuccessIsRunning("view around done", Sequence("view around", memory=False, children=[
        IsViewAroundDue(ctx), ClockTimeout("view around timeout", ViewAround(ctx, name="look around"),
                                           config.view_around.time_limit_s, clock),
    ]))

    final = Sequence("final goal", memory=False, children=[NavigateToFinalGoal(ctx)])

    priorities = Selector("priorities", memory=False, children=[kidnap_guard, relocalize, recover, follow, view,
                                                                    final])
    return Sequence("mission", memory=False, children=[gather, IsMissionAlive(ctx), priorities])


def build_tree(config: MissionConfig, robot: Robot, emit: EventSink = ignore_event,
               fuse: Optional[Fusion] = None, grid: Any = None,
               namespace: str = blackboard.NAMESPACE) -> py_trees.trees.BehaviourTree:
    """The mission tree wrapped in a py_trees ``BehaviourTree`` (setup done); see :func:`build_root`."""
    root = build_root(config, robot, emit, fuse or fuse_observations, grid, namespace)
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(timeout=15.0)
    return tree


def branch_node(root: py_trees.behaviour.Behaviour, name: str) -> py_trees.behaviour.Behaviour:
    """Find a node by name (names are unique in the mission tree)."""
    for node in root.iterate():
        if node.name == name:
            return node
    raise KeyError(name)


def active_branch(root: py_trees.behaviour.Behaviour,
                  priorities: Optional[py_trees.behaviour.Behaviour] = None) -> str:
    """Name of the priority branch that ran last tick ('' before the first tick).
    Pass the ``priorities`` node to skip searching for it."""
    priorities = priorities or branch_node(root, "priorities")
    child = priorities.current_child
    if child is None:
        return ""
    # the decorated branches carry the branch's sequence as their child
    if child.name not in BRANCHES and getattr(child, "decorated", None) is not None:
        return child.decorated.name
    return child.name
