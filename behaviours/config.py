"""Mission configuration: start and goal poses and every tunable of the mission tree.

Two file formats are read:

* a mission YAML (documented in the README; every key optional except ``start`` and
  ``goal``), e.g.::

      start: [-19.5, 0.0, 0.0]          # x m, y m, yaw deg (map frame)
      goal: "11.8, -9.81, TurtleBot4Directions.NORTH"
      waypoints: {min_observations: 2, resend_distance_m: 0.25}

* the seed's ``config/path_config.txt`` unchanged: one pose per line, start then goal,
  ``x, y, TurtleBot4Directions.NORTH``.

Units: metres, seconds, radians inside; user-facing angles are degrees in keys named
``*_deg``. Defaults are the seed's values (shared/SPEC.md section 5) unless noted.
Bad input raises :class:`ConfigError` naming the file, the line and the field.
"""
from __future__ import annotations

import dataclasses
import math
import re
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any, Mapping, Optional

import yaml

from planning.errors import InputError
from planning.geometry import Pose2D
from planning.rules import DEFAULT_SIDES, Side


class FusionPolicy(str, Enum):
    """Where waypoint targets come from (``waypoints.fusion``; the value is the YAML word)."""

    TRACKS = "tracks"   # the gate tracker (localization.tracks), the default
    SEED = "seed"       # the seed's average of the queued observations

    def __str__(self) -> str:
        return self.value

TURTLEBOT4_DIRECTIONS_DEG = {
    "NORTH": 0.0,
    "NORTH_WEST": 45.0,
    "WEST": 90.0,
    "SOUTH_WEST": 135.0,
    "SOUTH": 180.0,
    "SOUTH_EAST": 225.0,
    "EAST": 270.0,
    "NORTH_EAST": 315.0,
}


class ConfigError(InputError):
    """A bad mission config or path_config.txt; the message names file, line and field."""


@dataclass(frozen=True)
class WaypointConfig:
    """Gate observations -> waypoint targets (follow-waypoint branch)."""

    min_observations: int = 2  # fresh observations needed before a waypoint is targeted (seed)
    queue_size: int = 10  # observations kept (seed)
    observation_max_age_s: float = 15.0  # older observations are dropped (seed)
    outlier_distance_m: float = 2.0  # fusion drops observations farther than this from the mean (seed)
    # The goal lies this far past the gate along its direction: far enough that the robot,
    # stopping within Nav2's 0.25 m goal tolerance, is through the gate by more than the
    # simulated server's door margin (0.25 m), so the passed gate is a closed door behind it.
    # (0.35 m left the robot straddling the line, and the next target led it back through.)
    goal_beyond_gate_m: float = 0.55
    # A moved target is re-sent only beyond this distance. The seed's 0.03 m re-sent on every
    # observation; 0.25 m equals Nav2's xy goal tolerance, so a smaller shift cannot change
    # where the robot stops, and every re-send restarts Nav2's planner and controller.
    resend_distance_m: float = 0.25
    no_progress_timeout_s: float = 15.0  # seed MAX_TIME_WAYPOINTS, counted from the last progress
    progress_min_m: float = 0.1  # a distance decrease of at least this counts as progress
    finished_radius_m: float = 0.8  # a target within this of a reached/failed one is never chosen again
    # Where targets come from: "tracks" (default) = the gate tracker (localization.tracks: one
    # Kalman track per gate / single cone, confirmed after min_observations, marked passed when
    # the robot goes through, a reversed gate a one-way door for the planner); the target is the
    # nearest confirmed, not yet passed gate ahead. "seed" = the seed's average of the queued
    # observations (outliers beyond outlier_distance_m dropped) and the merged known cones.
    fusion: FusionPolicy = FusionPolicy.TRACKS
    track_association_m: float = 0.6  # tracks: an observation joins a track whose cones lie this near
    # tracks: after a silent kidnap (noticed late), passings this long before the detection are
    # forgotten (they were judged with a wrong pose); a sensed kidnap is noticed at once.
    track_silent_rewind_s: float = 10.0
    # tracks: a gate is a target only if passing it adds at most this much to the way to the
    # goal (straight to the gate + path from it, against the path from the robot; the static
    # map, behaviours.way). A gate seen down a side corridor is not chased (with one-way
    # gates, chasing one could leave no legal way back). A large value (1000): every gate, as the seed.
    detour_max_m: float = 5.0


@dataclass(frozen=True)
class ViewAroundConfig:
    """Look-around manoeuvre when a waypoint finished and no new one arrived."""

    enabled: bool = True
    # Relative turns (deg, +left): the seed's stop, right 15, stop, left 30, stop, right 15, stop.
    angles_deg: tuple[float, ...] = (-15.0, 30.0, -15.0)
    pause_s: float = 0.5  # stop between turns (and before the first)
    turn_rate_rad_s: float = 0.6  # peak turn rate (robot limit 1.0)
    angular_accel_rad_s2: float = 3.2  # seed velocity smoother limit
    heading_tolerance_deg: float = 2.0
    time_limit_s: float = 15.0  # bound on the whole manoeuvre


@dataclass(frozen=True)
class PeekConfig:
    """Look for a single cone's hidden partner (the follow-waypoint branch's ``peek for
    partner``) and the camera coverage it is judged on (``gather camera coverage``).

    A single cone may be half of a gate whose other cone the camera has not had in view: hidden
    behind a wall corner or outside its field of view. Before driving past a single-cone
    target, the robot turns in place towards the free cells near the cone that it could see
    from where it stands but has not seen yet (pure rotation passes no cone, SPEC section 1)."""

    enabled: bool = True
    # the camera: half of its horizontal field of view (the sim camera's atan2(cx 200, fx
    # 322.03) = 31.8 deg) and the range it detects cones at (the 150 px^2 box-area floor of
    # the 400 x 400 image: a 0.15 x 0.18 m cone is about 5 m away there)
    half_fov_deg: float = 31.8
    range_m: float = 5.0
    coverage_resolution_m: float = 0.1  # cells of the coverage grid
    coverage_rays: int = 33  # rays across the field of view, line of sight through the static map
    coverage_ticks: int = 3  # a cell is covered after this many ticks in view (a few camera frames)
    # where a partner may stand: free cells this far from the single cone (SPEC 1: gate cones
    # stand 0.6-2.5 m apart) and within pass_radius_m + sweep_margin_m of the robot and of the
    # way robot -> target -> goal (a cone farther off is not swept now: the SPEC's pass counts
    # within 1.5 m; cells farther away come nearer, or into view, as the robot goes on)
    partner_min_m: float = 0.6
    partner_max_m: float = 2.5
    pass_radius_m: float = 1.5
    sweep_margin_m: float = 0.3
    min_cells: int = 8  # fewer uncovered candidate cells than this: no peek (no dithering)
    max_peeks: int = 5  # per target
    # a wall corner shows the cells behind it a strip at a time as the robot goes on: the next
    # peek for the same target only this far (m) from where the last one stood
    min_travel_m: float = 0.25
    view_margin_deg: float = 6.0  # the turn brings the cells this far inside the field of view
    pause_s: float = 0.6  # stand and look after the turn (10 fps: several processed frames)
    turn_rate_rad_s: float = 1.0  # the base's limit: a peek is a short look, not a survey
    angular_accel_rad_s2: float = 3.2
    heading_tolerance_deg: float = 3.0
    time_limit_s: float = 8.0  # ClockTimeout of one peek


@dataclass(frozen=True)
class RelocalizeConfig:
    """Relocalization after a kidnap (sensed or silent)."""

    circle_radius_m: float = 0.2  # seed
    circle_speed_m_s: float = 0.2  # seed
    pause_fraction: float = 1.0 / 3.0  # pause = this x circle time (seed: a third)
    turn_rate_rad_s: float = 0.6  # turn in place when there is no room for the circle
    room_margin_m: float = 0.1  # clearance needed beyond circle diameter + robot radius
    # no circle where a known cone lies this near (m): a circle passes every cone within
    # 1.5 m (SPEC 1) on alternating sides; a turn in place passes none
    cone_clear_m: float = 2.0
    # cones seen this recently (s) are kept in the odometry frame for the manoeuvres: a kidnap
    # request forgets the map's cones, and a silent one may be a false alarm beside them
    recent_cones_s: float = 30.0
    robot_radius_m: float = 0.175
    max_attempts: int = 6  # failed manoeuvres before the mission ends `localization_lost`
    time_limit_s: float = 120.0  # ... or this long relocalizing, whatever the attempts
    request_timeout_s: float = 5.0  # bound on the relocalization service call
    settle_s: float = 1.0  # health must stay good this long before success
    local_std_xy_m: float = 1.0  # a loss with no sensed kidnap: first around the last estimate
    local_std_yaw_rad: float = 0.8  # ... with this spread
    local_check_s: float = 5.0  # an attempt around a pose still unhealthy after this goes global
    retry_std_xy_m: float = 0.3  # a retry around a healthy current estimate near the prior
    retry_std_yaw_rad: float = 0.3
    trusted_prior_m: float = 3.0  # "near the prior": the current estimate within this
    recheck_window_s: float = 30.0  # a loss this soon after relocalizing: that one is not trusted
    # A global attempt after one that failed drives a straight *leg* instead of the circle: in a
    # building with look-alike places (a corridor and its twin) a few metres of new view is
    # what tells them apart. Turn to the freest heading of the scan, drive at most leg_m, no
    # closer than leg_wall_margin_m to the scan's hits, stopping leg_cone_margin_m before any
    # known cone it would pass (SPEC 1); shorter than leg_min_m: the circle instead.
    leg_m: float = 3.0
    leg_min_m: float = 1.0
    leg_speed_m_s: float = 0.2
    leg_wall_margin_m: float = 0.4
    leg_cone_margin_m: float = 0.3
    leg_fresh_s: float = 1.0  # while driving, camera sightings this recent can stop the leg
    # A leg the behavior server stops for a collision ahead (a person coming the other way)
    # backs off this far (no cone passed), at 0.15 m/s: standing in a person's way is contact.
    leg_back_off_m: float = 0.4
    # After legs moved the robot more than return_min_m from where the relocalization began (the
    # landing pose of a kidnap: the route counts from there, SPEC 1), it drives back there
    # (through the planner, by the cone rules), at most return_time_s; then the mission goes on.
    return_min_m: float = 1.0
    return_time_s: float = 60.0


@dataclass(frozen=True)
class CostmapConfig:
    clear_timeout_s: float = 2.0  # bound on the clear-local-costmap service call


@dataclass(frozen=True)
class FinalGoalConfig:
    # Failed attempts at the final goal over the whole mission before it ends no_legal_path
    # (a hard cap; recovery.max_rounds bounds the rounds between attempts without progress).
    max_attempts: int = 20


@dataclass(frozen=True)
class RecoveryConfig:
    """The recovery branch: after a navigation goal (final goal or waypoint) failed (no path,
    no progress), one round of clear costmap -> wait -> back up (only where that passes no
    known cone) -> spin, then the goal is retried. Nav2's default navigate-to-pose tree:
    6 retries of clear costmaps, spin 1.57 rad, wait 5 s, back up 0.30 m at 0.15 m/s."""

    enabled: bool = True
    max_rounds: int = 6  # final goal: rounds in a row without progress, then no_legal_path (Nav2: 6)
    waypoint_rounds: int = 2  # a waypoint target: rounds, then it is given up (finished "failed")
    progress_reset_m: float = 1.0  # an attempt that got this much closer resets the round count
    wait_s: float = 5.0  # stand still: a person in the way may pass (Nav2: 5 s)
    backup_m: float = 0.30  # Nav2: 0.30 m ...
    backup_speed_m_s: float = 0.15  # ... at 0.15 m/s
    backup_min_m: float = 0.05  # less room than this behind (cones, sensed obstacles): no back-up
    # a known cone whose pass would come within this of the back-up's end counts as passed
    backup_cone_margin_m: float = 0.15
    spin_deg: float = 90.0  # relative turn in place, +left (Nav2: 1.57 rad)
    spin_rate_rad_s: float = 0.6  # turn rate when the backend has no manoeuvres of its own
    step_time_limit_s: float = 10.0  # ClockTimeout on each step (the wait: wait_s + this)


@dataclass(frozen=True)
class MissionConfig:
    """Everything the mission tree needs. Poses in the map frame (m, rad)."""

    start: Pose2D = Pose2D(0.0, 0.0, 0.0)
    goal: Pose2D = Pose2D(0.0, 0.0, 0.0)
    tick_rate_hz: float = 10.0  # the seed looped at 2 Hz
    waypoints: WaypointConfig = WaypointConfig()
    view_around: ViewAroundConfig = ViewAroundConfig()
    peek: PeekConfig = PeekConfig()
    relocalize: RelocalizeConfig = RelocalizeConfig()
    costmap: CostmapConfig = CostmapConfig()
    final_goal: FinalGoalConfig = FinalGoalConfig()
    recovery: RecoveryConfig = RecoveryConfig()
    sides: Mapping[str, Side] = field(default_factory=lambda: dict(DEFAULT_SIDES))
    source: Optional[str] = None


SECTIONS = {
    "waypoints": WaypointConfig,
    "view_around": ViewAroundConfig,
    "peek": PeekConfig,
    "relocalize": RelocalizeConfig,
    "costmap": CostmapConfig,
    "final_goal": FinalGoalConfig,
    "recovery": RecoveryConfig,
}

_POSE_STRING = re.compile(r"^\s*([^,]+),\s*([^,]+),\s*TurtleBot4Directions\.(\w+)\s*$")


def parse_pose_string(text: str, file: Optional[str], line: Optional[int], fld: str) -> Pose2D:
    """Parse ``x, y, TurtleBot4Directions.NAME`` (the seed's path_config.txt line)."""
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 3:
        raise ConfigError(f"expected 'x, y, TurtleBot4Directions.NAME' (3 fields), got {len(parts)}",
                          file, line, fld)
    m = _POSE_STRING.match(text)
    if not m:
        raise ConfigError(f"third field must be TurtleBot4Directions.NAME, got {parts[2]!r}", file, line, fld)
    x = _finite(m.group(1), file, line, f"{fld}.x")
    y = _finite(m.group(2), file, line, f"{fld}.y")
    name = m.group(3)
    if name not in TURTLEBOT4_DIRECTIONS_DEG:
        raise ConfigError(f"unknown direction {name!r} (one of {', '.join(TURTLEBOT4_DIRECTIONS_DEG)})",
                          file, line, fld)
    return Pose2D(x, y, math.radians(TURTLEBOT4_DIRECTIONS_DEG[name]))


def _finite(value: Any, file: Optional[str], line: Optional[int], fld: str) -> float:
    if isinstance(value, bool):
        raise ConfigError(f"expected a number, got {value!r}", file, line, fld)
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"expected a number, got {value!r}", file, line, fld) from None
    if not math.isfinite(number):
        raise ConfigError(f"must be finite, got {value!r}", file, line, fld)
    return number


def _read_text(path: Path) -> str:
    """A config file's text (UTF-8); a ConfigError when it cannot be read or decoded."""
    try:
        return path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError(f"cannot read: {err.strerror or err}", str(path)) from None
    except UnicodeDecodeError as err:
        raise ConfigError(f"not a UTF-8 text file (byte {err.start}: {err.reason}); save it as UTF-8",
                          str(path)) from None


def load_path_config(path: str | Path) -> tuple[Pose2D, Pose2D]:
    """Read the seed's path_config.txt: the first pose line is the start, the second the goal."""
    path = Path(path)
    text = _read_text(path)
    poses = []
    for number, raw in enumerate(text.splitlines(), start=1):
        if not raw.strip() or raw.lstrip().startswith("#"):
            continue
        fld = "start" if not poses else "goal"
        if len(poses) == 2:
            raise ConfigError("more than two poses (expected start, then goal)", str(path), number)
        poses.append(parse_pose_string(raw, str(path), number, fld))
    if len(poses) != 2:
        raise ConfigError(f"expected 2 pose lines (start, goal), found {len(poses)}", str(path))
    return poses[0], poses[1]


def _line_map(node: yaml.Node, prefix: str = "", out: Optional[dict] = None) -> dict:
    """Map dotted keys of a composed YAML mapping to 1-based line numbers."""
    out = {} if out is None else out
    if isinstance(node, yaml.MappingNode):
        for key_node, value_node in node.value:
            key = f"{prefix}{key_node.value}"
            out[key] = key_node.start_mark.line + 1
            _line_map(value_node, key + ".", out)
    return out


def _pose_field(value: Any, file: str, line: Optional[int], fld: str) -> Pose2D:
    if isinstance(value, str):
        return parse_pose_string(value, file, line, fld)
    if not isinstance(value, (list, tuple)) or len(value) != 3:
        raise ConfigError("expected [x, y, yaw_deg] or 'x, y, TurtleBot4Directions.NAME'", file, line, fld)
    x, y, yaw_deg = (_finite(v, file, line, f"{fld}[{i}]") for i, v in enumerate(value))
    return Pose2D(x, y, math.radians(yaw_deg))


def _section(cls: type, data: Any, file: str, lines: dict, name: str) -> Any:
    line = lines.get(name)
    if data is None:
        return cls()
    if not isinstance(data, Mapping):
        raise ConfigError("expected a mapping", file, line, name)
    known = {f.name: f for f in dataclasses.fields(cls)}
    values = {}
    for key, value in data.items():
        fld = f"{name}.{key}"
        kline = lines.get(fld, line)
        if key not in known:
            raise ConfigError(f"unknown key (known: {', '.join(known)})", file, kline, fld)
        default = known[key].default
        values[key] = _coerce(value, default, file, kline, fld)
    return cls(**values)


def _coerce(value: Any, default: Any, file: str, line: Optional[int], fld: str) -> Any:
    if isinstance(default, Enum):  # a closed set: one of its values
        choices = [member.value for member in type(default)]
        if not isinstance(value, str) or value not in choices:
            raise ConfigError(f"expected {' or '.join(choices)}, got {value!r}", file, line, fld)
        return type(default)(value)
    if isinstance(default, str):
        if not isinstance(value, str):
            raise ConfigError(f"expected a string, got {value!r}", file, line, fld)
        return value
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise ConfigError(f"expected true or false, got {value!r}", file, line, fld)
        return value
    if isinstance(default, int):
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"expected an integer, got {value!r}", file, line, fld)
        if value < 0:
            raise ConfigError(f"must not be negative, got {value}", file, line, fld)
        return value
    if isinstance(default, float):
        number = _finite(value, file, line, fld)
        if number < 0 and not fld.endswith("_deg"):
            raise ConfigError(f"must not be negative, got {value!r}", file, line, fld)
        return number
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)) or not value:
            raise ConfigError("expected a non-empty list of numbers", file, line, fld)
        return tuple(_finite(v, file, line, f"{fld}[{i}]") for i, v in enumerate(value))
    raise ConfigError("unsupported field", file, line, fld)  # pragma: no cover - schema bug


def _sides(data: Any, file: str, lines: dict) -> dict:
    sides = dict(DEFAULT_SIDES)
    if data is None:
        return sides
    if not isinstance(data, Mapping):
        raise ConfigError("expected a mapping colour: left|right|none", file, lines.get("sides"), "sides")
    for colour, side in data.items():
        fld = f"sides.{colour}"
        if colour not in DEFAULT_SIDES:
            raise ConfigError(f"unknown colour (one of {', '.join(DEFAULT_SIDES)})", file, lines.get(fld), fld)
        try:
            sides[colour] = Side(str(side))
        except ValueError:
            raise ConfigError(f"expected left, right or none, got {side!r}", file, lines.get(fld), fld) from None
    return sides


def load_config(path: str | Path, require_poses: bool = True) -> MissionConfig:
    """Load a mission YAML, or a seed path_config.txt (by its ``.txt`` suffix).

    require_poses: a YAML without ``start``/``goal`` is an error; False (the simulator, whose
    scenario has the poses) lets them default to the origin."""
    path = Path(path)
    file = str(path)
    if path.suffix == ".txt":
        start, goal = load_path_config(path)
        return MissionConfig(start=start, goal=goal, source=file)
    text = _read_text(path)
    try:
        node = yaml.compose(text, Loader=yaml.SafeLoader)
        data = yaml.safe_load(text)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        line = mark.line + 1 if mark else None
        problem = getattr(err, "problem", None) or "invalid YAML"
        raise ConfigError(f"invalid YAML: {problem}", file, line) from None
    if not isinstance(data, Mapping):
        raise ConfigError("expected a mapping at the top level", file, 1)
    lines = _line_map(node) if node is not None else {}
    top = {"start", "goal", "tick_rate_hz", "sides", *SECTIONS}
    scenario_keys = sorted(k for k in ("cones", "map", "obstacles", "kidnaps", "time_limit") if k in data)
    if scenario_keys:
        key = scenario_keys[0]
        raise ConfigError(f"this looks like a scenario file (it has {', '.join(scenario_keys)}); a config is a "
                          f"mission YAML (start, goal and sections {', '.join(sorted(SECTIONS))}) or the "
                          "seed's path_config.txt; a scenario goes as the positional argument of sim",
                          file, lines.get(key), key)
    for key in data:
        if key not in top:
            raise ConfigError(f"unknown key (known: {', '.join(sorted(top))})", file, lines.get(str(key)), str(key))
    for required in ("start", "goal"):
        if required not in data and require_poses:
            raise ConfigError("missing (the mission needs a start and a goal pose)", file, None, required)
    origin = [0.0, 0.0, 0.0]
    kwargs: dict[str, Any] = {
        "start": _pose_field(data.get("start", origin), file, lines.get("start"), "start"),
        "goal": _pose_field(data.get("goal", origin), file, lines.get("goal"), "goal"),
        "sides": _sides(data.get("sides"), file, lines),
        "source": file,
    }
    if "tick_rate_hz" in data:
        rate = _finite(data["tick_rate_hz"], file, lines.get("tick_rate_hz"), "tick_rate_hz")
        if rate <= 0:
            raise ConfigError(f"must be positive, got {rate}", file, lines.get("tick_rate_hz"), "tick_rate_hz")
        kwargs["tick_rate_hz"] = rate
    for name, cls in SECTIONS.items():
        kwargs[name] = _section(cls, data.get(name), file, lines, name)
    return MissionConfig(**kwargs)


def config_to_dict(config: MissionConfig) -> dict:
    """A plain, YAML-ready view of a config (angles in degrees), for logs and run folders."""

    def pose(p: Pose2D) -> list:
        return [p.x, p.y, math.degrees(p.yaw)]

    out: dict[str, Any] = {"start": pose(config.start), "goal": pose(config.goal),
                           "tick_rate_hz": config.tick_rate_hz}
    for name in SECTIONS:
        section = dataclasses.asdict(getattr(config, name))
        out[name] = {k: list(v) if isinstance(v, tuple) else v.value if isinstance(v, Enum) else v
                     for k, v in section.items()}
    out["sides"] = {c: s.value for c, s in config.sides.items()}
    return out
