"""The ``faults:`` section of a scenario (SPEC section 2 reserves the key; the format is ours).

Every field is optional; a missing field injects nothing, so a scenario without ``faults:``
runs exactly as before (same trajectory). Fractions are in [0, 1]; times in sim seconds.

```yaml
faults:
  detector_dropout: 0.2        # fraction of camera frames whose detections are all lost
  false_detections: 0.1        # fraction of camera frames that also report a phantom cone off the route
  depth_holes: 0.3             # fraction of frames with a NaN patch in the depth image (cones in it lose their depth)
  nav_goal_rejected: 0.2       # fraction of navigation goals the server rejects (they fail at once)
  nav_goal_aborted: 0.2        # fraction of accepted goals the server aborts 2-10 s later
  clear_costmap_timeout: 1.0   # fraction of clear-costmap calls that never answer
  relocalization_fails: 0.5    # fraction of relocalization calls that answer with a failure
  lidar_dropout: 0.2           # fraction of scans lost, in outages of lidar_outage_s
  lidar_outage_s: 1.0          # length of one lidar outage (default 1 s)
  pose_late_s: 0.5             # the pose estimate arrives this late (its stamp is that old)
  pose_missing: 0.05           # fraction of time without any pose estimate, in outages of pose_outage_s
  pose_outage_s: 1.0           # length of one pose outage (default 1 s)
```

The simulator (mission/sim/faults.py) draws every fault from its own random generator,
spawned from the run's seed: same scenario and seed => the same faults at the same times.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

#: fields that are fractions in [0, 1]
FRACTIONS = ("detector_dropout", "false_detections", "depth_holes", "nav_goal_rejected",
             "nav_goal_aborted", "clear_costmap_timeout", "relocalization_fails", "lidar_dropout",
             "pose_missing")
#: fields that are durations in seconds (>= 0; outages > 0)
DURATIONS = ("lidar_outage_s", "pose_late_s", "pose_outage_s")


@dataclass(frozen=True)
class Faults:
    """What to inject (see the module doc for each field's meaning). All zero: nothing."""

    detector_dropout: float = 0.0
    false_detections: float = 0.0
    depth_holes: float = 0.0
    nav_goal_rejected: float = 0.0
    nav_goal_aborted: float = 0.0
    clear_costmap_timeout: float = 0.0
    relocalization_fails: float = 0.0
    lidar_dropout: float = 0.0
    lidar_outage_s: float = 1.0
    pose_late_s: float = 0.0
    pose_missing: float = 0.0
    pose_outage_s: float = 1.0

    @property
    def any(self) -> bool:
        """Whether anything is injected at all."""
        return any(getattr(self, name) > 0.0 for name in FRACTIONS) or self.pose_late_s > 0.0

    def changed(self) -> dict[str, float]:
        """The fields that differ from the defaults, in declaration order (for scenario.yaml)."""
        default = Faults()
        return {f.name: getattr(self, f.name) for f in fields(self)
                if getattr(self, f.name) != getattr(default, f.name)}


KEYS = tuple(f.name for f in fields(Faults))


def parse_faults(reader: Any, node: Any, key: str = "faults") -> Faults:
    """``faults:`` from a composed YAML node, with the scenario reader's checks (unknown keys,
    types, non-finite numbers; errors name file, line and key)."""
    entries = reader.mapping(node, key, KEYS, what="a mapping of fault: value")
    values: dict[str, float] = {}
    for name, (_, vnode) in entries.items():
        full = f"{key}.{name}"
        if name in FRACTIONS:
            value = reader.number(vnode, full, minimum=0.0)
            if value > 1.0:
                reader.fail(vnode, full, f"a fraction must be in 0..1, got {value:g}")
        elif name in ("lidar_outage_s", "pose_outage_s"):
            value = reader.number(vnode, full, positive=True)
        else:
            value = reader.number(vnode, full, minimum=0.0)
        values[name] = value
    return Faults(**values)


def faults_yaml(faults: Faults) -> str:
    """The ``faults:`` line of a scenario.yaml ("" when nothing is injected)."""
    changed = faults.changed()
    if not changed:
        return ""
    return "faults: {" + ", ".join(f"{k}: {float(v)!r}" for k, v in changed.items()) + "}"
