"""Property-based tests of every loader: any input ends in a result or the documented error.

The documented error of every loader is a ``ValueError`` subclass with ``one_line()`` (the
project's InputError family: scenario, config, map and image errors); the CLI prints it as
one line and exits 2. Anything else (a KeyError, a TypeError, numpy's or OpenCV's own
exceptions) would be a crash of the CLI, and fails these tests. Examples are few and
small so that the file runs in a few seconds.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import cv2
import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from behaviours.config import SECTIONS, load_config, load_path_config
from mission.scenario import DEFAULT_MISSION_PATH, TOP_KEYS, parse_scenario
from planning.maps import load_map

FAST = settings(max_examples=40, deadline=None, database=None,  # no example database in the checkout
                suppress_health_check=[HealthCheck.too_slow])


def documented(fn, *args):
    """Call a loader; return its result, or None when it raised the documented error."""
    try:
        return fn(*args)
    except ValueError as err:
        assert hasattr(err, "one_line"), f"{type(err).__name__} without one_line(): {err}"
        line = err.one_line()
        assert isinstance(line, str) and line and "\n" not in line
        return None


# YAML-ish values: what a user could write under any key
scalars = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6),
                    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=12))
def _containers(inner):
    return st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=8), inner, max_size=3)


values = st.recursive(scalars, _containers, max_leaves=10)
poses = st.one_of(st.lists(st.one_of(st.floats(-50, 50), scalars), min_size=0, max_size=4),
                  st.sampled_from(["1, 2, TurtleBot4Directions.NORTH", "1, 2, 90", "x, y, z", "1,2"]),
                  values)


def _dump(doc) -> str:
    try:
        return yaml.safe_dump(doc, allow_unicode=True)
    except yaml.YAMLError:
        return str(doc)


def mutated(text: str):
    """Text with a few characters replaced, cut or inserted."""
    return st.tuples(st.integers(0, max(len(text) - 1, 0)), st.integers(0, 8), st.text(max_size=6)).map(
        lambda c: text[:c[0]] + c[2] + text[c[0] + c[1]:])


# ------------------------------------------------------------------------ scenario
scenario_docs = st.dictionaries(
    st.one_of(st.sampled_from(TOP_KEYS + ("faults",)), st.text(max_size=6)),
    st.one_of(values, poses,
              st.lists(st.lists(st.one_of(st.floats(-30, 30), st.sampled_from(["red", "blue", "pink"])),
                                max_size=4), max_size=3),
              st.lists(st.dictionaries(st.sampled_from(["box", "circle", "path", "speed", "at", "to",
                                                        "sensed", "lift_s"]), values, max_size=3),
                       max_size=2)),
    max_size=7)


@FAST
@given(st.one_of(scenario_docs.map(_dump), st.text(max_size=200),
                 mutated(DEFAULT_MISSION_PATH.read_text(encoding="utf-8"))))
def test_scenario_text_loads_or_fails_documented(text):
    documented(parse_scenario, text, "s.yaml", False)


# ------------------------------------------------------------------------ mission config
config_docs = st.dictionaries(
    st.one_of(st.sampled_from(["start", "goal", "tick_rate_hz", "sides", *SECTIONS]), st.text(max_size=6)),
    st.one_of(values, poses, st.dictionaries(st.text(max_size=10), values, max_size=3)),
    max_size=6)


@FAST
@given(st.one_of(config_docs.map(_dump), st.binary(max_size=120).map(lambda b: b.decode("latin-1"))),
       st.sampled_from(["utf-8", "utf-16", "latin-1"]))
def test_mission_config_loads_or_fails_documented(text, encoding):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "mission.yaml"
        path.write_bytes(text.encode(encoding, errors="replace"))
        documented(load_config, path)


pose_lines = st.one_of(
    st.tuples(st.one_of(st.floats(), st.text(max_size=5)), st.one_of(st.floats(), st.text(max_size=5)),
              st.one_of(st.sampled_from(["TurtleBot4Directions.NORTH", "TurtleBot4Directions.EAST",
                                         "TurtleBot4Directions.UP", "NORTH", ""]), st.text(max_size=8)))
    .map(lambda p: f"{p[0]}, {p[1]}, {p[2]}"),
    st.text(max_size=30))


@FAST
@given(st.lists(pose_lines, max_size=4), st.sampled_from(["utf-8", "utf-16"]))
def test_seed_path_config_loads_or_fails_documented(lines, encoding):
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "path_config.txt"
        path.write_bytes("\n".join(lines).encode(encoding, errors="replace"))
        documented(load_path_config, path)


# ------------------------------------------------------------------------ Nav2 maps
map_docs = st.fixed_dictionaries(
    {},
    optional={"image": st.one_of(st.just("map.pgm"), st.just("missing.pgm"), values),
              "resolution": st.one_of(st.floats(-1, 1), values),
              "origin": st.one_of(st.lists(st.floats(-5, 5), min_size=3, max_size=3), values),
              "negate": st.one_of(st.sampled_from([0, 1, True]), values),
              "occupied_thresh": st.one_of(st.floats(0, 1), values),
              "free_thresh": st.one_of(st.floats(0, 1), values),
              "mode": st.one_of(st.sampled_from(["trinary", "scale", "raw", "Scale", "bogus"]), values)})

images = st.one_of(
    st.binary(max_size=64),
    st.tuples(st.integers(1, 12), st.integers(1, 12), st.sampled_from([1, 2, 3, 4]),
              st.sampled_from([np.uint8, np.uint16]), st.sampled_from([".pgm", ".png"]),
              st.integers(0, 2**32 - 1)).map(lambda a: _encoded(*a)))


def _encoded(w, h, channels, dtype, ext, seed):
    rng = np.random.default_rng(seed)
    top = 255 if dtype == np.uint8 else 65535
    shape = (h, w) if channels == 1 else (h, w, channels)
    img = rng.integers(0, top + 1, size=shape).astype(dtype)
    if ext == ".pgm" and channels != 1:
        ext = ".png"
    if ext == ".png" and channels == 2:
        img = img[:, :, 0]
    ok, buf = cv2.imencode(ext, img)
    return buf.tobytes() if ok else b""


@FAST
@given(map_docs, images)
def test_map_yaml_and_image_load_or_fail_documented(doc, image):
    with tempfile.TemporaryDirectory() as folder:
        (Path(folder) / "map.pgm").write_bytes(image)
        path = Path(folder) / "map.yaml"
        path.write_text(_dump(doc), encoding="utf-8")
        grid = documented(load_map, path)
        if grid is not None:
            assert grid.occupied.shape == grid.free.shape and not (grid.occupied & grid.free).any()


# ------------------------------------------------------------------------ images (cone-mission detect)
@FAST
@given(images, st.sampled_from(["rgb", "depth"]), st.sampled_from([".png", ".jpg", ".npy"]))
def test_image_files_load_or_fail_documented(data, kind, ext):
    from mission.commands.detect import read_depth, read_rgb
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / f"image{ext}"
        path.write_bytes(data)
        img = documented(read_rgb if kind == "rgb" else read_depth, str(path))
        if img is not None and kind == "rgb":
            assert img.ndim == 3 and img.shape[2] == 3


@FAST
@given(st.tuples(st.integers(1, 6), st.integers(1, 6)), st.sampled_from(["f4", "f8", "u2", "i4", "b1"]),
       st.booleans())
def test_npy_depth_arrays_load_or_fail_documented(shape, dtype, flat):
    from mission.commands.detect import read_depth
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "depth.npy"
        arr = np.ones(shape[0] * shape[1] if flat else shape, dtype=dtype)
        np.save(path, arr)
        depth = documented(read_depth, str(path))
        if depth is not None:
            assert depth.ndim == 2
