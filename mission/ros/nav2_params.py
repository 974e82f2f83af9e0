"""The Nav2 parameters cone-mission runs with: its layer (``ros/params/nav2_layer.yaml``) merged
over the TurtleBot4's own ``nav2.yaml``, and the checks that the result brings Nav2 up.

Used by the launch file (at launch, on the robot's installed turtlebot4_navigation file) and by
the tests (on the copy in ``../shared/upstream``). Imports no ROS (yaml only), so the launch file
and the tests can use it anywhere.

Merge rule: mappings merge key by key (recursively); any other value (scalar, list) of the layer
replaces the base's. Facts from shared/SPEC.md section 7 (Nav2 1.3.13, Jazzy).
"""
from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Dict, Iterator, List, Mapping, Tuple

import yaml

PARAMS_DIR = Path(__file__).resolve().parents[2] / "ros" / "params"
LAYER_FILE = PARAMS_DIR / "nav2_layer.yaml"
BT_XML_FILE = PARAMS_DIR / "navigate_to_pose_no_blind_recovery.xml"

#: The nodes Jazzy's nav2_bringup navigation_launch.py lifecycle-manages (SPEC section 7).
JAZZY_MANAGED_NODES = ("controller_server", "smoother_server", "planner_server", "route_server",
                       "behavior_server", "velocity_smoother", "collision_monitor", "bt_navigator",
                       "waypoint_follower", "docking_server")
#: Humble's navigation_launch.py manages no collision_monitor, docking_server or route_server.
HUMBLE_MANAGED_NODES = tuple(n for n in JAZZY_MANAGED_NODES
                             if n not in ("collision_monitor", "docking_server", "route_server"))
#: Keys a node cannot configure without (dotted, under ros__parameters).
REQUIRED_KEYS: Dict[str, Tuple[str, ...]] = {
    "collision_monitor": ("polygons", "observation_sources"),
    "docking_server": ("dock_plugins",),
    "behavior_server": ("behavior_plugins",),
    "controller_server": ("controller_plugins",),
    "planner_server": ("planner_plugins",),
}
#: Behaviour-server plugins the mission's own manoeuvres use (Spin, BackUp, DriveOnHeading, Wait).
MISSION_BEHAVIORS = ("nav2_behaviors::Spin", "nav2_behaviors::BackUp",
                     "nav2_behaviors::DriveOnHeading", "nav2_behaviors::Wait")


def load_yaml(path) -> Dict[str, Any]:
    with open(path) as f:
        data = yaml.safe_load(f) or {}
    if not isinstance(data, dict):
        raise ValueError(f"{path}: expected a mapping at the top")
    return data


def merge(base: Mapping[str, Any], layer: Mapping[str, Any]) -> Dict[str, Any]:
    """``layer`` over ``base`` (neither is changed): mappings merge, other values replace."""
    out = copy.deepcopy(dict(base))
    for key, value in layer.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def layered_params(base: Mapping[str, Any], layer: Mapping[str, Any] | None = None,
                   bt_xml: str | None = None, use_sim_time: bool | None = None) -> Dict[str, Any]:
    """The parameters Nav2 runs with: ``layer`` (default: the shipped layer) over ``base``,
    bt_navigator's ``default_nav_to_pose_bt_xml`` set to ``bt_xml`` (default: the shipped tree),
    and ``use_sim_time`` on every node when given."""
    out = merge(base, load_yaml(LAYER_FILE) if layer is None else layer)
    bt = out.setdefault("bt_navigator", {}).setdefault("ros__parameters", {})
    bt["default_nav_to_pose_bt_xml"] = str(BT_XML_FILE if bt_xml is None else bt_xml)
    if use_sim_time is not None:
        for _, params in node_sections(out):
            params["use_sim_time"] = bool(use_sim_time)
    return out


def write_layered(base_file, out_file, use_sim_time: bool | None = None,
                  layer_file=None, bt_xml: str | None = None) -> Path:
    """Write :func:`layered_params` of the YAML ``base_file`` to ``out_file``; returns its path."""
    layer = load_yaml(layer_file) if layer_file else None
    data = layered_params(load_yaml(base_file), layer, bt_xml, use_sim_time)
    out = Path(out_file)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(yaml.safe_dump(data, sort_keys=False))
    return out


def node_sections(params: Mapping[str, Any]) -> Iterator[Tuple[str, Dict[str, Any]]]:
    """(node name, its ros__parameters) for every node in a parameter file, nested ones too
    (``local_costmap: local_costmap: ros__parameters``)."""
    for name, block in params.items():
        if not isinstance(block, dict):
            continue
        if isinstance(block.get("ros__parameters"), dict):
            yield str(name).lstrip("/"), block["ros__parameters"]
        else:
            yield from node_sections(block)


def leaf_paths(d: Mapping[str, Any], prefix: str = "") -> Iterator[str]:
    """Dotted paths of the non-mapping values of ``d``."""
    for k, v in d.items():
        path = f"{prefix}{k}"
        if isinstance(v, Mapping) and v:
            yield from leaf_paths(v, path + ".")
        else:
            yield path


def _get(d: Mapping[str, Any], dotted: str) -> Any:
    for part in dotted.split("."):
        if not isinstance(d, Mapping) or part not in d:
            return None
        d = d[part]
    return d


def bringup_problems(params: Mapping[str, Any],
                     managed: Tuple[str, ...] = JAZZY_MANAGED_NODES) -> List[str]:
    """Why Nav2 would not come up with ``params`` (empty: nothing found): a managed node without
    a section, a required key missing, the mission's behaviour plugins or BT XML not set."""
    sections = dict(node_sections(params))
    problems = [f"no section for the managed node {n}" for n in managed if n not in sections]
    for node, keys in REQUIRED_KEYS.items():
        if node in sections:
            problems += [f"{node}: required key {k} missing" for k in keys
                         if _get(sections[node], k) in (None, [], "")]
    behaviors = sections.get("behavior_server", {})
    plugins = {_get(behaviors, f"{name}.plugin") for name in behaviors.get("behavior_plugins", [])}
    problems += [f"behavior_server: plugin {p} not loaded" for p in MISSION_BEHAVIORS
                 if p not in plugins]
    if not _get(sections.get("bt_navigator", {}), "default_nav_to_pose_bt_xml"):
        problems.append("bt_navigator: default_nav_to_pose_bt_xml not set")
    return problems


def unknown_layer_keys(layer: Mapping[str, Any], *upstream: Mapping[str, Any]) -> List[str]:
    """Dotted leaf paths of ``layer`` found in none of the ``upstream`` parameter files. An
    observation source the layer adds (named in ``observation_sources``) is checked against the
    keys of the upstream ``scan`` source of the same layer."""
    known = set()
    for up in upstream:
        known.update(leaf_paths(up))
    unknown = []
    for path in leaf_paths(layer):
        if path in known or _as_scan_source(layer, path) in known:
            continue
        unknown.append(path)
    return unknown


def _as_scan_source(layer: Mapping[str, Any], path: str) -> str:
    parts = path.split(".")
    for i in range(1, len(parts) - 1):
        sources = _get(layer, ".".join(parts[:i] + ["observation_sources"]))
        if isinstance(sources, str) and parts[i] in sources.split() and parts[i] != "scan":
            return ".".join(parts[:i] + ["scan"] + parts[i + 1:])
    return path
