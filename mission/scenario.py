"""Scenario files (shared/SPEC.md section 2): the world a simulated mission runs in.

This module owns the scenario data types, the YAML loader (:func:`load_scenario`) and the
writer of a run folder's ``scenario.yaml`` (:func:`scenario_to_yaml`). Poses are in the map frame
(m, rad inside; the file gives yaw in degrees). Obstacles are unknown to the robot's map.
"""
from __future__ import annotations

import json
import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Optional, Union

import yaml

from mission.faults import Faults, faults_yaml, parse_faults
from planning.errors import InputError
from planning.geometry import Pose2D, wrap_angle
from planning.rules import COLOURS, Cone


@dataclass(frozen=True)
class Obstacle:
    """An obstacle unknown to the map.

    Static box: ``box = (xmin, ymin, xmax, ymax)``. Circle: ``circle = (x, y, r)``.
    Moving circle: also ``path`` (points visited in order from the start, then back:
    ping-pong) at ``speed`` m/s.
    """

    box: Optional[tuple[float, float, float, float]] = None
    circle: Optional[tuple[float, float, float]] = None
    path: tuple[tuple[float, float], ...] = ()
    speed: float = 0.0

    @property
    def moving(self) -> bool:
        return self.circle is not None and bool(self.path) and self.speed > 0.0

    def position_at(self, t: float) -> tuple[float, float]:
        """Centre of a circle obstacle at sim time ``t`` (s); boxes return their centre."""
        if self.box is not None:
            x0, y0, x1, y1 = self.box
            return ((x0 + x1) / 2.0, (y0 + y1) / 2.0)
        assert self.circle is not None
        x, y, _ = self.circle
        if not self.moving:
            return (x, y)
        legs = [(x, y), *self.path]
        loop = legs + legs[-2::-1]  # ping-pong: there and back along the same points
        lengths = [math.dist(a, b) for a, b in zip(loop, loop[1:])]
        total = sum(lengths)
        if total <= 0.0:
            return (x, y)
        s = (t * self.speed) % total
        for (a, b), length in zip(zip(loop, loop[1:]), lengths):
            if s <= length and length > 0.0:
                f = s / length
                return (a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1]))
            s -= length
        return loop[-1]


@dataclass(frozen=True)
class Kidnap:
    """At sim time ``at`` (s) the robot is lifted for ``lift_s`` seconds (kidnap flag true
    while ``sensed``), then set down at ``to``; ``sensed=False`` moves it instantly, no flag."""

    at: float
    to: Pose2D
    sensed: bool = True
    lift_s: float = 3.0


@dataclass
class Scenario:
    """A whole mission world. ``map_path`` None means the bundled default map."""

    start: Pose2D
    goal: Pose2D
    map_path: Optional[Path] = None
    cones: list[Cone] = field(default_factory=list)
    obstacles: list[Obstacle] = field(default_factory=list)
    kidnaps: list[Kidnap] = field(default_factory=list)
    time_limit: float = 900.0
    seed: int = 0
    source: Optional[Path] = None  # the YAML file it came from
    faults: Faults = field(default_factory=Faults)  # injected by the simulator (mission/faults.py)
    #: line (1-based) of each field in the source file: "start", "cones[2]", "kidnaps[0].to", ...
    lines: dict[str, int] = field(default_factory=dict, repr=False, compare=False)


# ----------------------------------------------------------------------------------------
# Loader (SPEC section 2) and writer (the run folder's scenario.yaml)
# ----------------------------------------------------------------------------------------

#: TurtleBot4Directions (turtlebot4_navigation): yaw in degrees, counter-clockwise from +x.
DIRECTIONS_DEG: dict[str, float] = {
    "NORTH": 0.0, "NORTH_WEST": 45.0, "WEST": 90.0, "SOUTH_WEST": 135.0,
    "SOUTH": 180.0, "SOUTH_EAST": 225.0, "EAST": 270.0, "NORTH_EAST": 315.0,
}

TOP_KEYS = ("map", "start", "goal", "cones", "obstacles", "kidnaps", "time_limit", "seed", "faults")
OBSTACLE_KEYS = ("box", "circle", "path", "speed")
KIDNAP_KEYS = ("at", "to", "sensed", "lift_s")
DEFAULT_MISSION_PATH = Path(__file__).resolve().parent / "data" / "default_mission.yaml"


class ScenarioError(InputError):
    """A bad scenario file: ``one_line()`` names the file, the line and the key."""


def bundled_map_path() -> Path:
    """The bundled default map (planning/data/default_map.yaml), absolute."""
    from planning.maps import default_map_path
    return Path(default_map_path()).resolve()


def _kind(value: Any) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "boolean"
    if isinstance(value, (int, float)):
        return "number"
    if isinstance(value, str):
        return f"string '{value}'" if len(value) <= 40 else "a string"
    return type(value).__name__


class _Reader:
    """Turns composed YAML nodes into typed values; every error carries file, line and key."""

    def __init__(self, file: Optional[str]):
        self.file = file
        self._ctor = yaml.SafeLoader("")

    def fail(self, node: Optional[yaml.Node], key: Optional[str], message: str):
        line = node.start_mark.line + 1 if node is not None else None
        raise ScenarioError(message, file=self.file, line=line, field=key)

    def value(self, node: yaml.Node, key: str) -> Any:
        if not isinstance(node, yaml.ScalarNode):
            what = "a list" if isinstance(node, yaml.SequenceNode) else "a mapping"
            self.fail(node, key, f"expected a single value, got {what}")
        return self._ctor.construct_object(node, deep=True)

    def number(self, node: yaml.Node, key: str, minimum: Optional[float] = None,
               positive: bool = False) -> float:
        value = self.value(node, key)
        if isinstance(value, str) and node.style is None:
            try:  # PyYAML (YAML 1.1) reads plain "1e3" as a string; accept it as a number
                value = float(value)
            except ValueError:
                pass
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            self.fail(node, key, f"expected a number, got {_kind(value)}")
        value = float(value)
        if not math.isfinite(value):
            self.fail(node, key, f"expected a finite number, got {value}")
        if positive and value <= 0.0:
            self.fail(node, key, f"must be > 0, got {value:g}")
        if minimum is not None and value < minimum:
            self.fail(node, key, f"must be >= {minimum:g}, got {value:g}")
        return value

    def integer(self, node: yaml.Node, key: str, minimum: Optional[int] = None) -> int:
        value = self.value(node, key)
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(node, key, f"expected an integer, got {_kind(value)}")
        if minimum is not None and value < minimum:
            self.fail(node, key, f"must be >= {minimum}, got {value}")
        return int(value)

    def boolean(self, node: yaml.Node, key: str) -> bool:
        value = self.value(node, key)
        if not isinstance(value, bool):
            self.fail(node, key, f"expected true or false, got {_kind(value)}")
        return value

    def string(self, node: yaml.Node, key: str) -> str:
        value = self.value(node, key)
        if not isinstance(value, str):
            self.fail(node, key, f"expected a string, got {_kind(value)}")
        return value

    def seq(self, node: yaml.Node, key: str, length: Optional[int] = None,
            what: str = "a list") -> list[yaml.Node]:
        if not isinstance(node, yaml.SequenceNode):
            self.fail(node, key, f"expected {what}")
        if length is not None and len(node.value) != length:
            self.fail(node, key, f"expected {what}, got {len(node.value)} items")
        return list(node.value)

    def mapping(self, node: yaml.Node, key: Optional[str], allowed: tuple[str, ...],
                what: str = "a mapping") -> dict[str, tuple[yaml.Node, yaml.Node]]:
        if not isinstance(node, yaml.MappingNode):
            self.fail(node, key, f"expected {what}")
        out: dict[str, tuple[yaml.Node, yaml.Node]] = {}
        for knode, vnode in node.value:
            name = self._ctor.construct_object(knode) if isinstance(knode, yaml.ScalarNode) else None
            full = f"{key}.{name}" if key else str(name)
            if not isinstance(name, str):
                self.fail(knode, key, f"keys must be strings, got {_kind(name)}")
            if name not in allowed:
                self.fail(knode, full, f"unknown key (expected one of: {', '.join(allowed)})")
            if name in out:
                self.fail(knode, full, "duplicate key")
            out[name] = (knode, vnode)
        return out

    def pose(self, node: yaml.Node, key: str) -> Pose2D:
        """``[x, y, yaw_deg]`` or ``"x, y, TurtleBot4Directions.NAME"`` (yaw also in degrees)."""
        if isinstance(node, yaml.ScalarNode):
            text = self.value(node, key)
            if not isinstance(text, str):
                self.fail(node, key, "expected [x, y, yaw_deg] or \"x, y, TurtleBot4Directions.NAME\"")
            parts = [p.strip() for p in text.split(",")]
            if len(parts) != 3:
                self.fail(node, key, "expected \"x, y, TurtleBot4Directions.NAME\" (3 comma-separated parts)")
            nums = []
            for part in parts[:2]:
                try:
                    v = float(part)
                except ValueError:
                    self.fail(node, key, f"'{part}' is not a number")
                if not math.isfinite(v):
                    self.fail(node, key, f"expected a finite number, got {part}")
                nums.append(v)
            direction = parts[2]
            name = direction.split(".", 1)[1] if direction.startswith("TurtleBot4Directions.") else direction
            if name in DIRECTIONS_DEG:
                yaw_deg = DIRECTIONS_DEG[name]
            else:
                try:
                    yaw_deg = float(direction)
                except ValueError:
                    self.fail(node, key, f"unknown direction '{direction}' (expected TurtleBot4Directions."
                                         f"{{{'|'.join(DIRECTIONS_DEG)}}} or degrees)")
                if not math.isfinite(yaw_deg):
                    self.fail(node, key, f"expected a finite yaw, got {direction}")
            return Pose2D(nums[0], nums[1], wrap_angle(math.radians(yaw_deg)))
        items = self.seq(node, key, 3, what="[x, y, yaw_deg]")
        x = self.number(items[0], f"{key}[0]")
        y = self.number(items[1], f"{key}[1]")
        yaw_deg = self.number(items[2], f"{key}[2]")
        return Pose2D(x, y, wrap_angle(math.radians(yaw_deg)))

    def point(self, node: yaml.Node, key: str) -> tuple[float, float]:
        items = self.seq(node, key, 2, what="[x, y]")
        return (self.number(items[0], f"{key}[0]"), self.number(items[1], f"{key}[1]"))

    def cone(self, node: yaml.Node, key: str) -> Cone:
        items = self.seq(node, key, 3, what="[x, y, colour]")
        x = self.number(items[0], f"{key}[0]")
        y = self.number(items[1], f"{key}[1]")
        colour = self.value(items[2], f"{key}[2]")
        if not isinstance(colour, str) or colour.strip().lower() not in COLOURS:
            self.fail(items[2], f"{key}[2]", f"unknown colour {_kind(colour)} (expected {'|'.join(COLOURS)})")
        return Cone(x, y, colour.strip().lower())

    def obstacle(self, node: yaml.Node, key: str) -> Obstacle:
        fields = self.mapping(node, key, OBSTACLE_KEYS, what="{box: [...]} or {circle: [...]} mapping")
        if ("box" in fields) == ("circle" in fields):
            self.fail(node, key, "needs exactly one of 'box' or 'circle'")
        if "box" in fields:
            for extra in ("path", "speed"):
                if extra in fields:
                    self.fail(fields[extra][0], f"{key}.{extra}", "only circle obstacles can move")
            vnode = fields["box"][1]
            items = self.seq(vnode, f"{key}.box", 4, what="[xmin, ymin, xmax, ymax]")
            x0, y0, x1, y1 = (self.number(n, f"{key}.box[{i}]") for i, n in enumerate(items))
            if not (x0 < x1 and y0 < y1):
                self.fail(vnode, f"{key}.box", "needs xmin < xmax and ymin < ymax")
            return Obstacle(box=(x0, y0, x1, y1))
        vnode = fields["circle"][1]
        items = self.seq(vnode, f"{key}.circle", 3, what="[x, y, r]")
        cx = self.number(items[0], f"{key}.circle[0]")
        cy = self.number(items[1], f"{key}.circle[1]")
        r = self.number(items[2], f"{key}.circle[2]", positive=True)
        path: tuple[tuple[float, float], ...] = ()
        speed = 0.0
        if "path" in fields:
            pnode = fields["path"][1]
            pts = self.seq(pnode, f"{key}.path", what="a list of [x, y] points")
            if not pts:
                self.fail(pnode, f"{key}.path", "needs at least one [x, y] point")
            path = tuple(self.point(p, f"{key}.path[{i}]") for i, p in enumerate(pts))
            if "speed" not in fields:
                self.fail(fields["path"][0], f"{key}.speed", "a moving obstacle needs 'speed' (m/s)")
        if "speed" in fields:
            if "path" not in fields:
                self.fail(fields["speed"][0], f"{key}.path", "'speed' given without 'path'")
            speed = self.number(fields["speed"][1], f"{key}.speed", minimum=0.0)
        return Obstacle(circle=(cx, cy, r), path=path, speed=speed)

    def kidnap(self, node: yaml.Node, key: str) -> Kidnap:
        fields = self.mapping(node, key, KIDNAP_KEYS, what="{at: s, to: [x, y, yaw_deg]} mapping")
        for required in ("at", "to"):
            if required not in fields:
                self.fail(node, f"{key}.{required}", "missing")
        at = self.number(fields["at"][1], f"{key}.at", minimum=0.0)
        to = self.pose(fields["to"][1], f"{key}.to")
        sensed = self.boolean(fields["sensed"][1], f"{key}.sensed") if "sensed" in fields else True
        lift_s = self.number(fields["lift_s"][1], f"{key}.lift_s", minimum=0.0) if "lift_s" in fields else 3.0
        return Kidnap(at=at, to=to, sensed=sensed, lift_s=lift_s)


def parse_scenario(text: str, source: Optional[Union[str, Path]] = None,
                   check_map: bool = True) -> Scenario:
    """Parse scenario YAML text; ``source`` names the file (relative map paths start there).

    Raises :class:`ScenarioError` naming file, line and key on any deviation from SPEC
    section 2 (unknown keys, wrong types, non-finite numbers, unknown colours, negative
    durations, a missing map file when ``check_map``).
    """
    file = str(source) if source is not None else None
    reader = _Reader(file)
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.MarkedYAMLError as err:
        mark = err.problem_mark or err.context_mark
        problem = (err.problem or err.context or "invalid YAML").strip()
        raise ScenarioError(f"invalid YAML: {problem}", file=file,
                            line=mark.line + 1 if mark else None) from None
    except yaml.YAMLError as err:
        raise ScenarioError(f"invalid YAML: {str(err).splitlines()[0]}", file=file) from None
    if root is None:
        raise ScenarioError("empty scenario (needs at least 'start' and 'goal')", file=file)
    fields = reader.mapping(root, None, TOP_KEYS, what="a mapping of scenario keys")
    for required in ("start", "goal"):
        if required not in fields:
            reader.fail(root, required, "missing")

    def get(name: str) -> Optional[yaml.Node]:
        if name not in fields:
            return None
        vnode = fields[name][1]
        if isinstance(vnode, yaml.ScalarNode) and vnode.tag == "tag:yaml.org,2002:null":
            return None  # `key:` with no value means the default
        return vnode

    map_path: Optional[Path] = None
    mnode = get("map")
    if mnode is not None:
        rel = Path(os.path.expanduser(reader.string(mnode, "map")))
        base = Path(file).resolve().parent if file else Path.cwd()
        map_path = rel if rel.is_absolute() else (base / rel)
        map_path = Path(os.path.normpath(map_path))
        if check_map and not map_path.is_file():
            reader.fail(mnode, "map", f"map file not found: {map_path}")

    start = reader.pose(fields["start"][1], "start")
    goal = reader.pose(fields["goal"][1], "goal")
    cones = [reader.cone(n, f"cones[{i}]") for i, n in
             enumerate(reader.seq(get("cones"), "cones", what="a list of [x, y, colour]"))] \
        if get("cones") is not None else []
    obstacles = [reader.obstacle(n, f"obstacles[{i}]") for i, n in
                 enumerate(reader.seq(get("obstacles"), "obstacles", what="a list of obstacles"))] \
        if get("obstacles") is not None else []
    kidnaps = [reader.kidnap(n, f"kidnaps[{i}]") for i, n in
               enumerate(reader.seq(get("kidnaps"), "kidnaps", what="a list of kidnaps"))] \
        if get("kidnaps") is not None else []
    tnode = get("time_limit")
    time_limit = reader.number(tnode, "time_limit", positive=True) if tnode is not None else 900.0
    snode = get("seed")
    seed = reader.integer(snode, "seed", minimum=0) if snode is not None else 0
    fnode = get("faults")
    faults = parse_faults(reader, fnode) if fnode is not None else Faults()
    return Scenario(start=start, goal=goal, map_path=map_path, cones=cones, obstacles=obstacles,
                    kidnaps=kidnaps, time_limit=time_limit, seed=seed, faults=faults,
                    source=Path(file).resolve() if file else None, lines=_field_lines(fields, get))


def _field_lines(fields: dict, get) -> dict[str, int]:
    """Line numbers of the fields the geometry checks name (mission.scenario_check)."""
    lines: dict[str, int] = {}
    for key in ("start", "goal"):
        lines[key] = fields[key][1].start_mark.line + 1
    for key in ("cones", "kidnaps"):
        node = get(key)
        for i, item in enumerate(node.value if isinstance(node, yaml.SequenceNode) else ()):
            lines[f"{key}[{i}]"] = item.start_mark.line + 1
            if key == "kidnaps" and isinstance(item, yaml.MappingNode):
                for knode, vnode in item.value:
                    if isinstance(knode, yaml.ScalarNode) and knode.value == "to":
                        lines[f"kidnaps[{i}].to"] = vnode.start_mark.line + 1
    return lines


def load_scenario(path: Union[str, Path], check_map: bool = True) -> Scenario:
    """Load a scenario file (SPEC section 2). The map path is resolved relative to the file.

    Raises :class:`ScenarioError` (a ``ValueError``) whose ``one_line()`` names file, line, key.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ScenarioError(f"cannot read scenario: {err.strerror or err}", file=str(path)) from None
    except UnicodeDecodeError:
        raise ScenarioError("not a UTF-8 text file", file=str(path)) from None
    return parse_scenario(text, source=path, check_map=check_map)


def default_scenario() -> Scenario:
    """The bundled default mission (mission/data/default_mission.yaml) on the bundled map."""
    return load_scenario(DEFAULT_MISSION_PATH)


def _num(v: float) -> str:
    v = float(v)
    if v == 0.0:
        return "0.0"  # no "-0.0"
    return repr(v)


def _deg(yaw: float) -> str:
    return _num(round(math.degrees(yaw), 9))


def _pose_yaml(p: Pose2D) -> str:
    return f"[{_num(p.x)}, {_num(p.y)}, {_deg(p.yaw)}]"


def scenario_to_yaml(scenario: Scenario, map_abs: bool = True) -> str:
    """The scenario as YAML in SPEC section 2 format (the run folder's ``scenario.yaml``).

    ``map_abs``: write the map as an absolute path (the bundled map's when ``map_path`` is
    None), so the file is valid wherever it is copied; otherwise the stored path, or no
    ``map`` key for the bundled map. Yaw is written in degrees; ``seed`` is always written.
    """
    lines = []
    map_path = scenario.map_path
    if map_abs:
        map_path = Path(os.path.abspath(map_path)) if map_path is not None else bundled_map_path()
    if map_path is not None:
        lines.append(f"map: {json.dumps(str(map_path))}")
    lines.append(f"start: {_pose_yaml(scenario.start)}")
    lines.append(f"goal: {_pose_yaml(scenario.goal)}")
    if scenario.cones:
        lines.append("cones:")
        lines += [f"  - [{_num(c.x)}, {_num(c.y)}, {c.colour}]" for c in scenario.cones]
    if scenario.obstacles:
        lines.append("obstacles:")
        for ob in scenario.obstacles:
            if ob.box is not None:
                lines.append("  - {box: [" + ", ".join(_num(v) for v in ob.box) + "]}")
            else:
                assert ob.circle is not None
                text = "  - {circle: [" + ", ".join(_num(v) for v in ob.circle) + "]"
                if ob.path:
                    pts = ", ".join(f"[{_num(x)}, {_num(y)}]" for x, y in ob.path)
                    text += f", path: [{pts}], speed: {_num(ob.speed)}"
                lines.append(text + "}")
    if scenario.kidnaps:
        lines.append("kidnaps:")
        for k in scenario.kidnaps:
            lines.append(f"  - {{at: {_num(k.at)}, to: {_pose_yaml(k.to)}, "
                         f"sensed: {'true' if k.sensed else 'false'}, lift_s: {_num(k.lift_s)}}}")
    lines.append(f"time_limit: {_num(scenario.time_limit)}")
    lines.append(f"seed: {int(scenario.seed)}")
    if faults_yaml(scenario.faults):
        lines.append(faults_yaml(scenario.faults))
    return "\n".join(lines) + "\n"
