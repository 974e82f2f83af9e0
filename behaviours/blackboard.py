"""The blackboard schema: every key the mission tree uses, its type, meaning and ONE writer.

Data flows one way: gathering behaviours copy the backend's observations onto the
blackboard, the priority branches read them and command the backend through the port.
Behaviours access keys only through py_trees blackboard clients made by :func:`attach`,
which registers READ or WRITE access and refuses a WRITE from anyone but the key's owner.
Where several behaviours need a key changed (clear the observation queue on a kidnap,
latch or release relocalization), they write a *request* key of their own that the owner
carries out on its next tick.

A tree's keys live in its own namespace (``/mission`` unless the tree factory is given
another), so that trees in distinct namespaces share nothing. Each key is declared once, in
:data:`KEYS`, with its type, meaning, writer and initial value. Poses are in the map frame
(m, rad); times are backend-clock seconds.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Iterable, Optional

import py_trees

from behaviours.coverage import CameraCoverage
from behaviours.robot import PoseEstimate
from localization.tracks import TrackKind
from perception.observation import GateObservation
from planning.geometry import Point2D, Pose2D
from planning.rules import Cone, Gate

NAMESPACE = "/mission"


@dataclass(frozen=True)
class Target:
    """A waypoint target: where to pass a gate.

    point: the gate's midpoint (map frame, m); direction: legal traversal heading (rad);
    goal: the navigation goal just beyond the gate along ``direction``;
    observations: how many observations were fused into it; single_cone: one cone virtual.
    """

    target_id: int
    point: Point2D
    direction: float
    goal: Pose2D
    observations: int
    single_cone: bool = False


@dataclass(frozen=True)
class FinishedTarget:
    """A target the robot reached or gave up on; never chosen again (matched by position)."""

    target_id: int
    point: Point2D
    outcome: str  # "reached" | "failed"
    t: float


@dataclass(frozen=True)
class RecentCone:
    """A real cone the camera saw lately, in the ODOMETRY frame (m): placed with the estimate
    and the odometry of the tick its observation arrived, so it stays where it is relative to
    the robot when localization re-initialises (odometry has no jumps). stamp: the
    observation's backend time (s)."""

    x: float
    y: float
    colour: str
    stamp: float


@dataclass(frozen=True)
class TrackedGate:
    """One gate track as the tree sees it (a snapshot of localization.tracks.GateTrack).

    track_id: the tracker's id (a target made from it has the same ``target_id``);
    kind: "gate" (both cones real) or "single" (one cone, the seed's virtual partner);
    point: where to pass (gate midpoint; a single cone's virtual midpoint clamped into free
    space), map frame (m); direction: legal traversal heading (rad);
    confirmed: seen ``min_observations`` times; legal: not rejected by the map (outside it, in
    a wall or unknown space); passed: the robot went through it (never a target again);
    selectable: confirmed, legal, not passed and the robot on its entry side now (a gate seen
    from its exit side is a one-way door: never a target, still a constraint);
    distance: from the estimated pose at the last tick (m); observations: count fused;
    cones: its real cones (planning.rules.Cone); gate: the planning.rules.Gate, None for a
    single cone.
    """

    track_id: int
    kind: TrackKind
    point: Point2D
    direction: float
    confirmed: bool
    legal: bool
    passed: bool
    selectable: bool
    distance: float
    observations: int
    cones: tuple = ()
    gate: Optional[Gate] = None

    @property
    def single_cone(self) -> bool:
        return self.kind == TrackKind.SINGLE


@dataclass(frozen=True)
class Key:
    """One blackboard key: everything about it in one place.

    type: a type or a tuple of types (isinstance check); doc: its meaning; writer: the one
    behaviour class (or non-behaviour owner such as ``"MissionRunner"``) allowed WRITE access,
    one instance per tree; initial: the value :func:`reset` writes (``ABSENT``: none, the key
    exists once its writer first ran); items: for a tuple key, the type of its items (checked
    by :func:`type_errors`).
    """

    name: str
    type: Any
    doc: str
    writer: str
    initial: Any
    items: Optional[type] = None


ABSENT = object()
_NONE = type(None)
_NEVER = float("-inf")

KEYS: dict[str, Key] = {k.name: k for k in (
    Key("start", Pose2D, "mission start pose (map)", "SetMissionPoses", ABSENT),
    Key("goal", Pose2D, "mission final goal pose (map)", "SetMissionPoses", ABSENT),
    Key("pose", (PoseEstimate, _NONE), "estimated pose + health, None before the first estimate",
        "GatherLocalization", None),
    Key("localization_health", float, "health in [0, 1] of the estimate (1 = scan fits the map)",
        "GatherLocalization", 0.0),
    Key("lost", bool, "localization health bad: a silent kidnap or divergence", "GatherLocalization", False),
    Key("kidnapped", bool, "the lift flag: robot off the floor (Create3 /kidnap_status)", "GatherKidnap",
        False),
    Key("clearance_m", (float, _NONE), "smallest lidar range around the robot (m), None without scan",
        "GatherScan", None),
    Key("free_m", tuple, "free distance (m) of a robot-wide strip along each of the scan summary's headings "
        "(k * 2 pi / n from ahead, base_link) while a relocalization is needed, else ()", "GatherScan", (), float),
    Key("observations", tuple, "pending GateObservations, oldest first, at most queue_size, none older "
        "than observation_max_age_s", "GatherObservations", (), GateObservation),
    Key("recent_cones", tuple, "real cones of the observations of the last relocalize.recent_cones_s, "
        "odometry frame, merged; kept through a kidnap request (a silent one may be a false alarm next to "
        "the cones just seen) and emptied while lifted: what the relocalization manoeuvres keep clear of "
        "once the map's cones are forgotten; () without odometry", "GatherObservations", (), RecentCone),
    Key("observation_clear_request", float, "time of the latest request to empty the observation queue "
        "(-inf: none)", "HandleKidnap", _NEVER),
    Key("relocalization_request", float, "time of the latest kidnap that needs relocalization (-inf: none)",
        "HandleKidnap", _NEVER),
    Key("kidnap_sensed", bool, "the latest kidnap was a lift (sensed), not a loss of health (silent)",
        "HandleKidnap", False),
    Key("relocalization_done", float, "time relocalization last succeeded (-inf: never)", "Relocalize",
        _NEVER),
    Key("return_pose", (tuple, _NONE), "(time, Pose2D map) of the latest relocalization whose legs moved "
        "the robot off where it began: where it began, to drive back to; None: none", "Relocalize", None),
    Key("relocalization_failed", bool, "relocalization gave up: the mission ends localization_lost",
        "Relocalize", False),
    Key("relocalization_needed", bool, "latched from a kidnap until relocalization succeeds",
        "LatchRelocalization", False),
    Key("current_target", (Target, _NONE), "the waypoint being pursued, None when there is none",
        "SelectWaypoint", None),
    Key("finished_targets", tuple, "FinishedTargets reached or failed, in order", "NavigateToWaypoint",
        (), FinishedTarget),
    Key("view_around_done_for", int, "target_id of the finished target whose view-around ran (-1: none)",
        "ViewAround", -1),
    Key("waypoint_failed_at", float, "time of the latest failed waypoint attempt that asks for a recovery "
        "round (-inf: none)", "NavigateToWaypoint", _NEVER),
    Key("final_goal_failed_at", float, "time of the latest failed final-goal attempt that asks for a "
        "recovery round (-inf: none)", "NavigateToFinalGoal", _NEVER),
    Key("recovery_done", float, "time the latest recovery round ended (-inf: never)", "EndRecoveryRound",
        _NEVER),
    Key("recovery_rounds", int, "recovery rounds completed in the mission", "EndRecoveryRound", 0),
    Key("final_goal_failed", bool, "navigation to the final goal gave up (recovery rounds used up)",
        "NavigateToFinalGoal", False),
    Key("known_cones", tuple, "fusion seed: real cones (map) seen so far, merged; the planner's obstacles "
        "(empty with fusion tracks: see gate_tracks)", "ShareKnownCones", (), Cone),
    Key("known_gates", tuple, "fusion seed: gates (map) seen so far; one-way doors and closed flanks for "
        "the planner (empty with fusion tracks: see gate_tracks)", "ShareKnownCones", (), Gate),
    Key("gate_tracks", tuple, "fusion tracks: TrackedGates by id; the confirmed legal ones (passed "
        "included) are the planner's cones and gates", "TrackGates", (), TrackedGate),
    Key("obstacle_cones", tuple, "cones with no side rule (green) seen while the pose was trusted, merged "
        "and confirmed (map): obstacles for the planner and the manoeuvres, never targets",
        "GatherObstacleCones", (), Cone),
    Key("camera_coverage", (CameraCoverage, _NONE), "the static map's cells the camera has had in view from "
        "the trusted estimated pose (behaviours.coverage; counts updated in place by its writer, readers only "
        "query it); a new, empty one after a kidnap; None without a map or with peek disabled",
        "GatherCameraCoverage", None),
    Key("mission_phase", str, "name of the active branch after the last tick", "MissionRunner", ""),
)}

class SchemaError(RuntimeError):
    """A behaviour asked for a key that is not in the schema, or WRITE access it does not own."""


_claimed: dict[str, str] = {}  # absolute key name -> the client that may write it
_clients: dict[str, list[py_trees.blackboard.Client]] = {}  # namespace -> clients since its reset


def _absolute(namespace: str, key: str) -> str:
    return f"{namespace.rstrip('/')}/{key}"


class KeyAccess:
    """A py_trees blackboard ``Client`` with cheap checked access to its own keys.

    ``bb.key`` reads and ``bb.key = value`` writes go straight to the blackboard's storage for
    the keys the client registered (READ for reads, WRITE for writes, checked against sets made
    once; a read is a property of the client's own subclass, made by :func:`_access_class`);
    anything else -- another key (py_trees' AttributeError), a missing value (KeyError), the
    client's own methods, or any access while py_trees' activity stream is on -- goes through
    the py_trees client itself, so behaviour and errors are py_trees'."""

    __slots__ = ("client", "_read", "_write")

    def __init__(self, client: py_trees.blackboard.Client, reads: dict[str, str], writes: dict[str, str]):
        object.__setattr__(self, "client", client)
        object.__setattr__(self, "_read", {**reads, **writes})  # a writer may read its own keys
        object.__setattr__(self, "_write", writes)

    def __getattr__(self, name: str) -> Any:
        full = self._read.get(name)
        if full is not None and py_trees.blackboard.Blackboard.activity_stream is None:
            storage = py_trees.blackboard.Blackboard.storage
            if full in storage:
                return storage[full]
        return getattr(self.client, name)

    def __setattr__(self, name: str, value: Any) -> None:
        full = self._write.get(name)
        if full is not None and py_trees.blackboard.Blackboard.activity_stream is None:
            py_trees.blackboard.Blackboard.storage[full] = value
        else:
            setattr(self.client, name, value)


def _reader(name: str, full: str) -> property:
    """``bb.name``: the value at ``full`` in the storage, else what the py_trees client says."""
    board = py_trees.blackboard.Blackboard

    def get(self: KeyAccess) -> Any:
        if board.activity_stream is None:
            try:
                return board.storage[full]
            except KeyError:
                pass
        return getattr(self.client, name)

    return property(get)


_access_classes: dict[tuple, type] = {}  # (key, absolute name) pairs -> their KeyAccess subclass


def _access_class(read: dict[str, str]) -> type:
    """The KeyAccess subclass with a read property per key of ``read`` (made once per key set:
    a property is found at once where ``__getattr__`` comes only after a failed lookup)."""
    spec = tuple(sorted(read.items()))
    cls = _access_classes.get(spec)
    if cls is None:
        props = {key: _reader(key, full) for key, full in spec if not hasattr(KeyAccess, key)}
        cls = _access_classes[spec] = type("KeyAccess", (KeyAccess,), {"__slots__": (), **props})
    return cls


def attach(owner: py_trees.behaviour.Behaviour | str, reads: Iterable[str] = (),
           writes: Iterable[str] = (), namespace: str = NAMESPACE) -> KeyAccess:
    """A blackboard client for ``owner`` (a behaviour, or the name of a non-behaviour writer
    such as ``"MissionRunner"``) with checked access to the keys in ``namespace``.

    READ access to any schema key; WRITE only to keys whose ``writer`` is the owner's class
    (or the given name), and only one client per key and namespace until the namespace's
    next :func:`reset`. Returns the py_trees client inside a :class:`KeyAccess` (same
    attribute access, cheaper; the client itself is ``.client``).
    """
    if isinstance(owner, str):
        writer, name = owner, owner
        client = py_trees.blackboard.Client(name=name, namespace=namespace)
    else:
        writer, name = type(owner).__name__, owner.name
        client = owner.attach_blackboard_client(name=name, namespace=namespace)
    for key in writes:
        spec = KEYS.get(key)
        if spec is None:
            raise SchemaError(f"unknown blackboard key {key!r}")
        if spec.writer != writer:
            raise SchemaError(f"{writer} may not write {key!r}: its one writer is {spec.writer}")
        full = _absolute(namespace, key)
        if full in _claimed and _claimed[full] != name:
            raise SchemaError(f"{key!r} already has a writer ({_claimed[full]!r}); {name!r} cannot be another")
        _claimed[full] = name
        client.register_key(key=key, access=py_trees.common.Access.WRITE)
    for key in reads:
        if key not in KEYS:
            raise SchemaError(f"unknown blackboard key {key!r}")
        client.register_key(key=key, access=py_trees.common.Access.READ)
    _clients.setdefault(namespace, []).append(client)
    reads_full = {k: _absolute(namespace, k) for k in reads}
    writes_full = {k: _absolute(namespace, k) for k in writes}
    return _access_class({**reads_full, **writes_full})(client, reads_full, writes_full)


def reset(namespace: str = NAMESPACE) -> None:
    """Start a fresh tree in ``namespace``: unregister the clients attached there since the
    last reset (py_trees' ``Client.unregister``), drop their writer claims and write every
    key's initial value. Keys and clients of other namespaces are left alone, so trees built
    in distinct namespaces coexist in one process; a tree built again in the same namespace
    replaces the previous one, which must not be ticked any more."""
    for client in _clients.pop(namespace, []):
        client.unregister(clear=True)
    for key, spec in KEYS.items():
        full = _absolute(namespace, key)
        _claimed.pop(full, None)
        if spec.initial is ABSENT:
            py_trees.blackboard.Blackboard.unset(full)
        else:
            py_trees.blackboard.Blackboard.set(full, spec.initial)


def read(key: str, namespace: str = NAMESPACE) -> Any:
    """Read a key outside the tree (runners, logs, tests)."""
    if key not in KEYS:
        raise SchemaError(f"unknown blackboard key {key!r}")
    return py_trees.blackboard.Blackboard.get(_absolute(namespace, key))


def type_errors(namespace: str = NAMESPACE) -> list[str]:
    """Keys whose current value does not have the declared type (for tests and debugging)."""
    errors = []
    for key, spec in KEYS.items():
        try:
            value = read(key, namespace)
        except KeyError:
            errors.append(f"{key}: missing")
            continue
        if not isinstance(value, spec.type):
            errors.append(f"{key}: {type(value).__name__} is not {spec.type}")
        if spec.items is not None and not all(isinstance(v, spec.items) for v in value):
            errors.append(f"{key}: items are not all {spec.items.__name__}")
    return errors
