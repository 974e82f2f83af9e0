"""``cone-mission detect IMAGE... [--depth DEPTH.png] [--detector color|learned|onnx:MODEL.onnx] [--out DIR] [--json]``

Runs the perception pipeline on image files: prints the detections (box, colour, score)
and, given the aligned depth image of each RGB image (uint16 PNG in millimetres, or a .npy
of float metres), the gates and the waypoint (the nearest gate) in the camera frame (x
forward, y left, z up; metres; directions in degrees). ``--out DIR`` writes the seed's
overlay as DIR/<stem>_overlay.png. ``--json`` prints one JSON object per image:
``{"image": path, "detections": [{"bbox": [x1, y1, x2, y2], "color": "red", "score": 0.9}, ...]}``
plus ``"gates"`` and ``"waypoint"`` when a depth image is given. Images that are not the
camera model's 400 x 400 use the same optics scaled to their size. A depth image must be
aligned to its RGB image: the OAK-D's 1280 x 720 stereo depth aligned to the preview, or
exactly the RGB image's size (pixel for pixel); any other size is an error, never resized
silently. In a batch every image is tried: each bad one is reported (one line on stderr; an
``{"image": path, "error": ...}`` object with ``--json``) and the others still run; the exit
status is then 2.
"""
from __future__ import annotations

import json
import math
import sys
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from mission.commands.argtypes import writable_folder
from planning.errors import InputError


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "detect", help="detect cones in images (and, with --depth, the gate waypoint)",
        description=__doc__.splitlines()[0].strip("`"))
    p.add_argument("images", nargs="+", metavar="IMAGE", help="RGB image files (PNG, JPEG)")
    p.add_argument("--depth", action="append", metavar="DEPTH.png", default=None,
                   help="aligned depth image (uint16 mm PNG or float-metre .npy); give one per IMAGE, in order")
    p.add_argument("--detector", default=None, metavar="SPEC",
                   help="color, learned (the shipped cone model; learned:MODEL.onnx for another), learned-flip (the "
                        "same with the flip test: twice the time), onnx:MODEL.onnx "
                        "(a YOLOv8 ONNX export) or torch:WEIGHTS.pt (the learned model in torch); default: "
                        "perception.detectors.DEFAULT_DETECTOR")
    p.add_argument("--colour", "--color", dest="colour", default="auto",
                   choices=("auto", "robust", "seed", "detector"),
                   help="colour classification: auto (default: classify what the detector left unknown), "
                        "robust, seed (the seed's k-means), detector")
    p.add_argument("--out", metavar="DIR", help="write overlay PNGs here")
    p.add_argument("--json", action="store_true", help="one JSON object per image on stdout")
    p.set_defaults(func=run)


def read_rgb(path: str) -> np.ndarray:
    from perception.errors import ImageError
    if not Path(path).is_file():
        raise ImageError("no such file", file=path, field="image")
    img = cv2.imread(path, cv2.IMREAD_COLOR)
    if img is None or img.size == 0:
        raise ImageError("cannot read as an image (not PNG/JPEG or corrupt)", file=path, field="image")
    return img


def read_depth(path: str) -> np.ndarray:
    from perception.errors import ImageError
    if not Path(path).is_file():
        raise ImageError("no such file", file=path, field="depth")
    if path.endswith(".npy"):
        try:
            depth = np.load(path, allow_pickle=False)
        except (ValueError, OSError, EOFError) as err:
            raise ImageError(f"cannot read .npy ({str(err).splitlines()[0] if str(err) else type(err).__name__})",
                             file=path, field="depth") from None
        if not isinstance(depth, np.ndarray):  # an .npz archive
            raise ImageError("expected one .npy array, got an archive of arrays", file=path, field="depth")
        if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
            raise ImageError(f"expected a 2D float array of metres, got {depth.dtype} {depth.shape}",
                             file=path, field="depth")
        return depth
    depth = cv2.imread(path, cv2.IMREAD_UNCHANGED)
    if depth is None or depth.size == 0:
        raise ImageError("cannot read as an image", file=path, field="depth")
    if depth.ndim != 2 or depth.dtype != np.uint16:
        raise ImageError(f"expected a single-channel 16-bit image in millimetres, got {depth.dtype} "
                         f"with shape {depth.shape}", file=path, field="depth")
    return depth


def check_depth_size(rgb: np.ndarray, depth: np.ndarray, depth_path: str, camera) -> None:
    """The depth image must be the camera's aligned depth size or the RGB image's size."""
    from perception.errors import ImageError
    h, w = rgb.shape[:2]
    dh, dw = depth.shape[:2]
    allowed = {(camera.depth_width, camera.depth_height), (w, h)}
    if (dw, dh) not in allowed:
        raise ImageError(f"depth image is {dw}x{dh} but its RGB image is {w}x{h}: an aligned depth image is "
                         f"{camera.depth_width}x{camera.depth_height} (the stereo depth aligned to the preview) "
                         f"or {w}x{h} (pixel for pixel); not resized, since another size would put the depth "
                         f"of the wrong place under each cone", file=depth_path, field="depth")


def gate_json(gate) -> dict:
    r = lambda v: round(float(v), 4)  # noqa: E731
    cone = lambda c: {"xyz": [r(c.x), r(c.y), r(c.z)], "color": c.colour, "virtual": bool(c.virtual)}  # noqa: E731
    return {"target": [r(v) for v in gate.target], "direction_deg": round(math.degrees(gate.direction), 2),
            "distance_m": r(gate.distance), "reversed": bool(gate.reversed),
            "left": cone(gate.left), "right": cone(gate.right),
            "pixels": [None if p is None else [round(float(p[0]), 1), round(float(p[1]), 1)] for p in gate.pixels]}


def run(args) -> int:
    from mission.detector_training.torch_detector import register as register_torch_backend
    from perception.detectors import make_detector
    from perception.overlay import draw_overlay

    depths = args.depth or []
    if depths and len(depths) != len(args.images):
        raise InputError(f"got {len(depths)} depth image(s) for {len(args.images)} image(s): give one per IMAGE",
                         field="--depth")
    register_torch_backend()            # "torch:WEIGHTS.pt" (imports torch only when used)
    detector = make_detector(args.detector) if args.detector else make_detector()
    out_dir = Path(args.out) if args.out else None
    if out_dir is not None:
        writable_folder(out_dir, "--out")
    used_names: set = set()
    failed = 0
    for i, path in enumerate(args.images):
        try:
            rgb, dets, gates = detect_one(path, depths[i] if depths else None, detector, args.colour)
        except ValueError as err:  # a bad image: report it and go on with the others
            if not hasattr(err, "one_line"):
                raise
            failed += 1
            print(f"cone-mission detect: error: {err.one_line()}", file=sys.stderr, flush=True)
            if args.json:
                print(json.dumps({"image": path, "error": err.one_line()}), flush=True)
            continue
        if out_dir is not None:
            name = f"{Path(path).stem}_overlay.png"
            k = 1
            while name in used_names:
                k += 1
                name = f"{Path(path).stem}_{k}_overlay.png"
            used_names.add(name)
            if not cv2.imwrite(str(out_dir / name), draw_overlay(rgb, dets, gates or ())):
                raise InputError("cannot write the overlay", file=str(out_dir / name), field="--out")
        if args.json:
            obj = {"image": path, "detections": [d.to_json() for d in dets]}
            if gates is not None:
                obj["gates"] = [gate_json(g) for g in gates]
                obj["waypoint"] = gate_json(gates[0]) if gates else None
            print(json.dumps(obj), flush=True)
        else:
            print(f"{path}: {len(dets)} cone(s)")
            for d in dets:
                b = ", ".join(f"{c:.0f}" for c in d.bbox)
                print(f"  [{b}] {d.colour} {d.score:.2f}")
            if gates is not None:
                if not gates:
                    print("  no waypoint (no cone passed the filters with a valid depth)")
                for k, g in enumerate(gates):
                    kind = "single cone" if g.is_single_cone else "gate"
                    print(f"  {'waypoint' if k == 0 else 'gate':8s} {kind}: target ({g.target[0]:.2f}, "
                          f"{g.target[1]:.2f}, {g.target[2]:.2f}) m, distance {g.distance:.2f} m, "
                          f"direction {math.degrees(g.direction):.1f} deg{', REVERSED (one-way door)' if g.reversed else ''}")
            sys.stdout.flush()
    return 2 if failed else 0


def detect_one(path: str, depth_path, detector, colour: str):
    """One image (and its depth image): (rgb, detections, gates or None). Raises ImageError."""
    from perception.camera import CameraModel
    from perception.manager import apply_colour
    from perception.waypoint import compute_gates

    rgb = read_rgb(path)
    depth = read_depth(depth_path) if depth_path else None
    gates = None
    if depth is not None:
        h, w = rgb.shape[:2]
        base = CameraModel()
        check_depth_size(rgb, depth, depth_path, base)
        camera = base.scaled_to(w, h) if (w, h) != (base.width, base.height) else base
        camera = replace(camera, depth_width=depth.shape[1], depth_height=depth.shape[0])
    dets = apply_colour(rgb, detector.detect(rgb), colour)
    if depth is not None:
        gates = compute_gates(dets, camera, depth)
    return rgb, dets, gates
