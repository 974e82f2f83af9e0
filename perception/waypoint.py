"""Cone boxes + depth -> gates in the camera frame -> gate observations in the map frame.

The seed's ``compute_waypoint`` (report 3.4, SPEC.md section 5), made robust:

1. box filters: area 150-15000 px^2 (400 x 400 image), width < height, bottom edge not on
   the image's bottom border, a colour with a side (red/orange left, yellow/blue right by
   default; unknown is dropped; green has no rule: located like the others, it is an
   obstacle (``obstacle_cones``), never part of a gate);
2. depth: ``Detection.depth_m`` when the camera knows it (the simulator's geometric camera),
   else the **median** of the valid pixels (not 0, NaN or 65535) of a centred ROI of 1/8 of
   the box's width x 1/8 of its height, scaled into the aligned depth image (uint16 mm or
   float metres); valid 0.75-8 m; ``OFFSET_DIST`` 0.1 m subtracted (the seed's make-up for
   the camera delay while moving);
3. the cone's foot (u = (x1+x2)/2, v = y2) back-projected with the pinhole model;
4. gates by 3D geometry (SPEC section 1's operational definition): every left-side cone with
   every right-side cone 0.6-2.5 m apart (in the floor plane) whose joining segment crosses
   the way -- the angle between the segment's normal and the camera's line of sight to its
   midpoint below 60 degrees; cones in a line along the view (a slalom) stay single cones --
   taken greedily narrowest first, each cone in one gate at most (not the seed's closest red
   and closest yellow taken independently, which mixes gates in a slalom); each cone left
   over gets a virtual partner 6 x its box width (in metres at its depth) to its missing
   side;
5. the midpoint is kept only if below the camera (z < 0), then put on the floor (z = -0.24);
   the direction is the legal heading (the left cone on the left); when the camera is on the
   gate's exit side (seen in reversed order: a one-way door from its wrong side)
   ``reversed`` is True; distance = |target|; the seed's four visualisation points.

Camera frame: x forward, y left, z up (m); directions in radians about z, 0 = straight
ahead. ``gate_to_map`` moves a gate into the map frame with the camera's mount offset and
the *estimated* base pose at the image stamp.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import List, Mapping, NamedTuple, Optional, Sequence, Tuple

import numpy as np

from perception.camera import CameraModel
from perception.detection import UNKNOWN, Detection
from perception.observation import ConeObservation, ConeSighting, GateObservation
from planning.geometry import Point2D, Pose2D, wrap_angle
from planning.rules import DEFAULT_SIDES, GATE_MAX_WIDTH_M, GATE_MIN_WIDTH_M, Side

Vec3 = Tuple[float, float, float]
Pixel = Tuple[float, float]


@dataclass
class WaypointParams:
    """The seed's constants (SPEC.md section 5), all configurable. Pixels refer to the RGB image."""

    min_area_px: float = 150.0
    max_area_px: float = 15000.0
    require_taller_than_wide: bool = True     # box width < height
    bottom_margin_px: float = 1.0             # y2 >= height - margin: the cone's foot is cut off
    roi_fraction: float = 1.0 / 8.0           # ROI = this fraction of the box's width and height
    min_valid_depth_px: int = 1               # valid depth pixels needed in the ROI
    min_depth_m: float = 0.75
    max_depth_m: float = 8.0                  # the seed's code allowed 12
    offset_dist_m: float = 0.1                # subtracted from the depth (seed OFFSET_DIST)
    use_foot_point: bool = True               # project (u, y2), else the box centre (the seed's code)
    virtual_offset_widths: float = 6.0        # virtual partner at this many box widths
    gate_min_width_m: float = GATE_MIN_WIDTH_M
    gate_max_width_m: float = GATE_MAX_WIDTH_M
    max_gate_normal_rad: float = math.radians(60.0)  # gate normal vs the line of sight (SPEC 1)
    require_below_camera: bool = True         # drop gates whose midpoint has z >= 0
    floor_z_m: float = -0.24                  # target z after the check (camera height)
    direction_arrow_m: float = 0.3            # length of the visualised direction (m)


DEFAULT_PARAMS = WaypointParams()


class CameraCone(NamedTuple):
    """A cone of a gate in the camera frame (m); ``virtual`` for the seed's made-up partner
    (whose colour is "unknown": it imposes no rule of its own)."""

    x: float
    y: float
    z: float
    colour: str
    virtual: bool = False


@dataclass(frozen=True)
class CameraGate:
    """A gate (or a single cone with its virtual partner) in the camera frame.

    target:    point to pass through, on the floor (x, y, z) m
    direction: legal traversal heading (rad, camera frame, 0 = straight ahead)
    left/right: the cone to keep on the left / right
    distance:  |target| (m)
    reversed:  the camera is on the gate's exit side (a one-way door seen from its wrong side)
    pixels:    the seed's visualisation points: left base, right base, midpoint, direction
               point; (u, v) RGB pixels or None
    detections: indices into the input detections of (left, right); None for a virtual cone
    """

    target: Vec3
    direction: float
    left: CameraCone
    right: CameraCone
    distance: float
    reversed: bool = False
    pixels: List[Optional[Pixel]] = field(default_factory=list)
    detections: Tuple[Optional[int], Optional[int]] = (None, None)

    @property
    def is_single_cone(self) -> bool:
        return self.left.virtual or self.right.virtual

    @property
    def width(self) -> float:
        return math.hypot(self.left.x - self.right.x, self.left.y - self.right.y)


@dataclass(frozen=True)
class LocatedCone:
    """A detection that passed the filters, with its 3D foot point (camera frame, m)."""

    index: int          # into the detections
    point: Vec3
    colour: str
    side: Side
    depth_m: float      # after the offset
    width_m: float      # box width at that depth
    foot_px: Pixel
    width_px: float


# --- filters and depth ---------------------------------------------------------------------

def box_rejection(det: Detection, camera: CameraModel, params: WaypointParams = DEFAULT_PARAMS) -> Optional[str]:
    """Why the seed's box filters reject ``det`` ("area", "aspect", "border"), or None."""
    x1, y1, x2, y2 = (float(c) for c in det.bbox)
    w, h = x2 - x1, y2 - y1
    if w <= 0 or h <= 0:
        return "area"
    area = w * h
    if area < params.min_area_px or area > params.max_area_px:
        return "area"
    if params.require_taller_than_wide and not w < h:
        return "aspect"
    if y2 >= camera.height - params.bottom_margin_px:
        return "border"
    return None


def roi_depth(depth_image: np.ndarray, bbox: Sequence[float], camera: CameraModel,
              params: WaypointParams = DEFAULT_PARAMS) -> Optional[float]:
    """Median depth (m) of the valid pixels of the box's centred ROI, or None.

    ``depth_image``: uint16 millimetres (0 and 65535 invalid) or float metres (NaN, inf and
    <= 0 invalid), aligned to the RGB image, ``camera.depth_height`` x ``camera.depth_width``.
    """
    x1, y1, x2, y2 = (float(c) for c in bbox)
    cu, cv = (x1 + x2) / 2.0, (y1 + y2) / 2.0
    hw, hh = (x2 - x1) * params.roi_fraction / 2.0, (y2 - y1) * params.roi_fraction / 2.0
    u1, v1 = camera.rgb_to_depth_px(cu - hw, cv - hh)
    u2, v2 = camera.rgb_to_depth_px(cu + hw, cv + hh)
    H, W = depth_image.shape[:2]
    iu1, iv1 = int(math.floor(u1)), int(math.floor(v1))
    iu2, iv2 = max(int(math.ceil(u2)), iu1 + 1), max(int(math.ceil(v2)), iv1 + 1)
    iu1, iu2 = max(0, iu1), min(W, iu2)
    iv1, iv2 = max(0, iv1), min(H, iv2)
    if iu2 <= iu1 or iv2 <= iv1:
        return None
    roi = depth_image[iv1:iv2, iu1:iu2]
    if roi.dtype == np.uint16:
        vals = roi[(roi != 0) & (roi != 65535)]
        scale = 0.001
    elif np.issubdtype(roi.dtype, np.floating):
        vals = roi[np.isfinite(roi) & (roi > 0)]
        scale = 1.0
    else:
        raise ValueError(f"depth image must be uint16 mm or float m, got {roi.dtype}")
    if vals.size < max(1, params.min_valid_depth_px):
        return None
    return float(np.median(vals)) * scale


def locate_cones(detections: Sequence[Detection], camera: CameraModel,
                 depth_image: Optional[np.ndarray] = None, params: WaypointParams = DEFAULT_PARAMS,
                 sides: Mapping[str, Side] = DEFAULT_SIDES, rule_free: bool = False) -> List[LocatedCone]:
    """The detections that pass the filters and have a valid depth, as 3D foot points: those
    with a side rule, or with ``rule_free`` those of a colour in ``sides`` without one (green)."""
    if depth_image is not None:
        if depth_image.ndim != 2 or depth_image.shape != (camera.depth_height, camera.depth_width):
            raise ValueError(f"depth image must be {camera.depth_height}x{camera.depth_width} "
                             f"(single channel), got shape {depth_image.shape}")
    out: List[LocatedCone] = []
    for i, det in enumerate(detections):
        side = sides.get(det.colour, Side.NONE)
        wanted = (side is Side.NONE and det.colour in sides) if rule_free else side is not Side.NONE
        if not wanted:
            continue
        if box_rejection(det, camera, params) is not None:
            continue
        if det.depth_m is not None:
            d = float(det.depth_m)
        elif depth_image is not None:
            d = roi_depth(depth_image, det.bbox, camera, params)
            if d is None:
                continue
        else:
            continue
        if not (math.isfinite(d) and params.min_depth_m <= d <= params.max_depth_m):
            continue
        d -= params.offset_dist_m
        if d <= 0:
            continue
        u, v = det.foot if params.use_foot_point else det.centre
        X, Y, Z = camera.backproject(u, v, d)
        out.append(LocatedCone(i, (float(X), float(Y), float(Z)), det.colour, side, d,
                               det.width * d / camera.fx, (float(u), float(v)), det.width))
    return out


# --- gates -----------------------------------------------------------------------------------

def _direction(left: Vec3, right: Vec3) -> float:
    """Legal heading (rad): the right->left vector turned by -90 degrees (planning.rules.Gate)."""
    dx, dy = left[0] - right[0], left[1] - right[1]
    return math.atan2(-dx, dy)


def normal_to_sight(a: Vec3, b: Vec3) -> float:
    """Angle (rad, 0..pi/2) between the normal of the floor segment a-b and the line of sight
    from the camera (the origin) to its midpoint: 0 when the segment crosses the view square
    on, pi/2 when it lies along the line of sight."""
    dx, dy = b[0] - a[0], b[1] - a[1]
    mx, my = (a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0
    seg, sight = math.hypot(dx, dy), math.hypot(mx, my)
    if seg <= 0.0 or sight <= 0.0:
        return math.pi / 2.0
    along = abs(dx * mx + dy * my) / (seg * sight)   # |cos| of segment vs sight
    return math.asin(min(1.0, along))


def pair_cones(cones: Sequence[LocatedCone], params: WaypointParams = DEFAULT_PARAMS
               ) -> Tuple[List[Tuple[LocatedCone, LocatedCone]], List[LocatedCone]]:
    """Pair left-side with right-side cones into gates: (left, right) pairs and the cones left
    over. Candidates are 0.6-2.5 m apart in the floor plane and cross the way (the angle
    between their segment's normal and the line of sight to its midpoint,
    :func:`normal_to_sight`, at most ``max_gate_normal_rad``); taken narrowest first, one gate
    per cone. Cones in a line along the view are single cones, whatever their spacing."""
    lefts = [c for c in cones if c.side is Side.LEFT]
    rights = [c for c in cones if c.side is Side.RIGHT]
    cand = []
    for a in lefts:
        for b in rights:
            width = math.hypot(a.point[0] - b.point[0], a.point[1] - b.point[1])
            if not params.gate_min_width_m <= width <= params.gate_max_width_m:
                continue
            if normal_to_sight(a.point, b.point) >= params.max_gate_normal_rad:
                continue
            cand.append((width, a.index, b.index, a, b))
    cand.sort(key=lambda t: (t[0], t[1], t[2]))
    used = set()
    pairs = []
    for _, ia, ib, a, b in cand:
        if ia in used or ib in used:
            continue
        used.update((ia, ib))
        pairs.append((a, b))
    rest = [c for c in cones if c.index not in used]
    return pairs, rest


def _target_and_pixels(left: CameraCone, right: CameraCone, lpx: Pixel, rpx: Pixel,
                       camera: CameraModel, params: WaypointParams):
    mid = ((left.x + right.x) / 2.0, (left.y + right.y) / 2.0, (left.z + right.z) / 2.0)
    if params.require_below_camera and not mid[2] < 0:
        return None
    target = (mid[0], mid[1], params.floor_z_m)
    direction = _direction(left, right)
    reversed_ = (target[0] * math.cos(direction) + target[1] * math.sin(direction)) < 0
    mid_px = ((lpx[0] + rpx[0]) / 2.0, (lpx[1] + rpx[1]) / 2.0)
    tip = (target[0] + params.direction_arrow_m * math.cos(direction),
           target[1] + params.direction_arrow_m * math.sin(direction), target[2])
    if tip[0] > 0.05 and target[0] > 0.05:
        # the arrow drawn from the midpoint pixel along the projected direction
        u0, v0 = camera.project(*target)
        u1, v1 = camera.project(*tip)
        dir_px = (mid_px[0] + float(u1 - u0), mid_px[1] + float(v1 - v0))
    else:
        dir_px = (mid_px[0], mid_px[1] + (30.0 if reversed_ else -30.0))
    distance = math.sqrt(target[0] ** 2 + target[1] ** 2 + target[2] ** 2)
    return target, direction, reversed_, distance, [lpx, rpx, mid_px, dir_px]


def compute_gates(detections: Sequence[Detection], camera: CameraModel,
                  depth_image: Optional[np.ndarray] = None, params: WaypointParams = DEFAULT_PARAMS,
                  sides: Mapping[str, Side] = DEFAULT_SIDES) -> List[CameraGate]:
    """Gates (and single cones with a virtual partner) seen in one frame, nearest first.

    ``depth_image``: aligned depth (uint16 mm or float m) for detections without
    ``depth_m``; may be None when every detection carries its depth. The seed used only the
    first gate. Raises ValueError on a depth image of the wrong shape or type.
    """
    cones = locate_cones(detections, camera, depth_image, params, sides)
    pairs, rest = pair_cones(cones, params)
    gates: List[CameraGate] = []
    for a, b in pairs:
        left = CameraCone(*a.point, a.colour, False)
        right = CameraCone(*b.point, b.colour, False)
        res = _target_and_pixels(left, right, a.foot_px, b.foot_px, camera, params)
        if res is None:
            continue
        target, direction, rev, dist, pixels = res
        gates.append(CameraGate(target, direction, left, right, dist, rev, pixels, (a.index, b.index)))
    for c in rest:
        off_m = params.virtual_offset_widths * c.width_m
        off_px = params.virtual_offset_widths * c.width_px
        real = CameraCone(*c.point, c.colour, False)
        if c.side is Side.LEFT:       # the partner goes to its right: -y, +u
            virt = CameraCone(c.point[0], c.point[1] - off_m, c.point[2], UNKNOWN, True)
            left, right = real, virt
            lpx, rpx = c.foot_px, (c.foot_px[0] + off_px, c.foot_px[1])
            idx = (c.index, None)
        else:
            virt = CameraCone(c.point[0], c.point[1] + off_m, c.point[2], UNKNOWN, True)
            left, right = virt, real
            lpx, rpx = (c.foot_px[0] - off_px, c.foot_px[1]), c.foot_px
            idx = (None, c.index)
        res = _target_and_pixels(left, right, lpx, rpx, camera, params)
        if res is None:
            continue
        target, direction, rev, dist, pixels = res
        gates.append(CameraGate(target, direction, left, right, dist, rev, pixels, idx))
    gates.sort(key=lambda g: (g.distance, g.target))
    return gates


def obstacle_cones(detections: Sequence[Detection], camera: CameraModel,
                   depth_image: Optional[np.ndarray] = None, params: WaypointParams = DEFAULT_PARAMS,
                   sides: Mapping[str, Side] = DEFAULT_SIDES) -> List[LocatedCone]:
    """The cones of a colour with no side rule (green) seen in one frame, nearest first:
    obstacles for the planner, never gates (same filters and depth as the gate cones)."""
    cones = locate_cones(detections, camera, depth_image, params, sides, rule_free=True)
    return sorted(cones, key=lambda c: (c.depth_m, c.index))


def nearest_gate(detections: Sequence[Detection], camera: CameraModel,
                 depth_image: Optional[np.ndarray] = None, params: WaypointParams = DEFAULT_PARAMS,
                 sides: Mapping[str, Side] = DEFAULT_SIDES) -> Optional[CameraGate]:
    """The seed's single waypoint: the nearest gate, or None."""
    gates = compute_gates(detections, camera, depth_image, params, sides)
    return gates[0] if gates else None


# --- camera -> map ----------------------------------------------------------------------------

def camera_to_map(x: float, y: float, base_pose: Pose2D, camera: CameraModel) -> Point2D:
    """A camera-frame floor point (m) -> the map frame, through the mount offset and the pose."""
    return base_pose.transform_point(x + camera.mount_x, y + camera.mount_y)


def gate_to_map(gate: CameraGate, base_pose: Pose2D, camera: CameraModel, stamp: float) -> GateObservation:
    """The gate in the map frame. ``base_pose``: the ESTIMATED pose of base_link in the map at
    the image stamp; ``stamp``: the image's backend time (s). The camera looks along base +x."""
    t = camera_to_map(gate.target[0], gate.target[1], base_pose, camera)
    lp = camera_to_map(gate.left.x, gate.left.y, base_pose, camera)
    rp = camera_to_map(gate.right.x, gate.right.y, base_pose, camera)
    return GateObservation(
        stamp=float(stamp), target=t, direction=wrap_angle(gate.direction + base_pose.yaw),
        left=ConeSighting(lp.x, lp.y, gate.left.colour, gate.left.virtual),
        right=ConeSighting(rp.x, rp.y, gate.right.colour, gate.right.virtual),
        distance=float(gate.distance), reversed=bool(gate.reversed))


def cone_to_map(cone: LocatedCone, base_pose: Pose2D, camera: CameraModel, stamp: float) -> ConeObservation:
    """A rule-free cone (``obstacle_cones``) in the map frame, with the ESTIMATED base pose at
    the image ``stamp`` (s); distance: from the camera (m)."""
    x, y, _ = cone.point
    p = camera_to_map(x, y, base_pose, camera)
    return ConeObservation(stamp=float(stamp), cone=ConeSighting(p.x, p.y, cone.colour, False),
                           distance=float(math.hypot(x, y)))
