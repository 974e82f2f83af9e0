"""Map loader: origin and row flip, negate, trinary/scale/raw, bad files, DIEM, default map."""
from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest

from planning.maps import MapError, OccupancyGrid, default_map_path, load_map, save_map


def write_map(tmp_path: Path, pixels: np.ndarray, name="m", ext="pgm", **keys) -> Path:
    img = tmp_path / f"{name}.{ext}"
    assert cv2.imwrite(str(img), pixels)
    doc = {"image": img.name, "resolution": 0.5, "origin": "[1.0, 2.0, 0.0]", "negate": 0,
           "occupied_thresh": 0.65, "free_thresh": 0.196}
    doc.update(keys)
    text = "".join(f"{k}: {v}\n" for k, v in doc.items() if v is not None)
    y = tmp_path / f"{name}.yaml"
    y.write_text(text)
    return y


# Image rows top -> bottom; columns left -> right. 0 black (occupied), 254 white (free),
# 205 grey (unknown with free_thresh 0.196).
IMG = np.array([[0, 254, 254, 205],
                [254, 254, 0, 254],
                [254, 205, 254, 0]], dtype=np.uint8)


def test_origin_and_row_flip(tmp_path):
    g = load_map(write_map(tmp_path, IMG))
    assert (g.width, g.height, g.resolution, g.origin) == (4, 3, 0.5, (1.0, 2.0))
    # iy = 0 is the image's LAST row (the bottom)
    assert g.occupied[0].tolist() == [False, False, False, True]
    assert g.unknown[0].tolist() == [False, True, False, False]
    assert g.occupied[2].tolist() == [True, False, False, False]
    assert g.free[1].tolist() == [True, True, False, True]
    # the lower-left corner of cell (0, 0) is the origin
    assert g.world_to_cell(1.0, 2.0) == (0, 0)
    assert g.world_to_cell(1.49, 2.49) == (0, 0)
    assert g.world_to_cell(0.99, 2.0) == (-1, 0)
    assert g.cell_to_world(3, 2) == (1.0 + 3.5 * 0.5, 2.0 + 2.5 * 0.5)
    # top-left pixel (occupied) is at the top-left of the map
    assert not g.is_free_world(1.1, 3.4)
    assert g.occupied[g.world_to_cell(1.1, 3.4)[::-1]]
    assert g.is_free_world(1.6, 3.4)
    assert not g.is_free_world(100.0, 3.4)
    assert not g.in_bounds(4, 0) and g.in_bounds(3, 2)
    xs = np.array([1.1, 1.6, -5.0])
    ys = np.array([3.4, 3.4, 3.4])
    assert g.is_free_world(xs, ys).tolist() == [False, True, False]
    ix, iy = g.world_to_cell(xs, ys)
    assert ix.tolist() == [0, 1, -12] and iy.tolist() == [2, 2, 2]
    assert g.source == str(tmp_path / "m.yaml")
    with pytest.raises(ValueError):
        g.occupied[0, 0] = True  # grids are immutable


def test_negate_swaps_free_and_occupied(tmp_path):
    plain = load_map(write_map(tmp_path, IMG))
    neg = load_map(write_map(tmp_path, IMG, name="n", negate=1))
    grey = np.flipud(IMG) == 205
    assert np.array_equal(neg.free, plain.occupied)
    # grey 205: occ = 205/255 = 0.80 > 0.65 with negate -> occupied, not unknown
    assert np.array_equal(neg.occupied, plain.free | grey)
    assert neg.occupied[0, 1] and plain.unknown[0, 1] and not neg.unknown.any()


def test_trinary_thresholds(tmp_path):
    row = np.array([[0, 80, 100, 128, 204, 206, 255]], dtype=np.uint8)
    g = load_map(write_map(tmp_path, row, mode="trinary"))
    # occ = 1 - v/255: 1.0, .686, .608, .498, .2, .192, 0
    assert g.occupied[0].tolist() == [True, True, False, False, False, False, False]
    assert g.free[0].tolist() == [False, False, False, False, False, True, True]
    assert g.unknown[0].tolist() == [False, False, True, True, True, False, False]
    assert g.occupancy[0].tolist() == [100, 100, -1, -1, -1, 0, 0]


def test_scale_mode_alpha_and_intermediate(tmp_path):
    bgra = np.zeros((1, 4, 4), dtype=np.uint8)
    bgra[0, :, :3] = np.array([0, 128, 255, 255])[:, None]
    bgra[0, :, 3] = [255, 255, 255, 100]  # the last pixel is transparent
    g = load_map(write_map(tmp_path, bgra, ext="png", mode="scale"))
    assert g.occupied[0].tolist() == [True, False, False, False]
    assert g.free[0].tolist() == [False, False, True, False]
    assert g.unknown[0].tolist() == [False, True, False, True]
    expect = round((1 - 128 / 255 - 0.196) / (0.65 - 0.196) * 100)
    assert g.occupancy[0].tolist() == [100, expect, 0, -1]


def test_raw_mode(tmp_path):
    row = np.array([[0, 10, 50, 90, 100, 101, 255]], dtype=np.uint8)
    g = load_map(write_map(tmp_path, row, mode="raw"))
    assert g.occupancy[0].tolist() == [0, 10, 50, 90, 100, -1, -1]
    assert g.free[0].tolist() == [True, True, False, False, False, False, False]
    assert g.occupied[0].tolist() == [False, False, False, True, True, False, False]


def test_colour_png_uses_channel_mean(tmp_path):
    bgr = np.zeros((1, 2, 3), dtype=np.uint8)
    bgr[0, 0] = (255, 255, 255)
    bgr[0, 1] = (0, 0, 255)  # mean 85 -> occ 0.67 -> occupied
    g = load_map(write_map(tmp_path, bgr, ext="png"))
    assert g.free[0].tolist() == [True, False]
    assert g.occupied[0].tolist() == [False, True]


def test_image_path_relative_to_yaml(tmp_path):
    sub = tmp_path / "maps"
    sub.mkdir()
    y = write_map(sub, IMG)
    elsewhere = tmp_path / "x"
    elsewhere.mkdir()
    import os

    cwd = os.getcwd()
    os.chdir(elsewhere)
    try:
        assert load_map(Path("..") / "maps" / "m.yaml").width == 4
    finally:
        os.chdir(cwd)
    assert load_map(y).height == 3


BAD = [
    ("resolution", {"resolution": None}),
    ("image", {"image": None}),
    ("origin", {"origin": None}),
    ("negate", {"negate": None}),
    ("occupied_thresh", {"occupied_thresh": None}),
    ("free_thresh", {"free_thresh": None}),
    ("resolution", {"resolution": ".nan"}),
    ("resolution", {"resolution": "-0.05"}),
    ("resolution", {"resolution": "fast"}),
    ("origin", {"origin": "[1.0, 2.0]"}),
    ("origin", {"origin": "[1.0, .inf, 0.0]"}),
    ("origin", {"origin": "[1.0, 2.0, 0.5]"}),
    ("negate", {"negate": 2}),
    ("occupied_thresh", {"occupied_thresh": 1.5}),
    ("free_thresh", {"free_thresh": 0.9}),
    ("mode", {"mode": "fuzzy"}),
    ("image", {"image": "nothere.pgm"}),
]


@pytest.mark.parametrize("key,change", BAD, ids=[f"{k}-{i}" for i, (k, _) in enumerate(BAD)])
def test_bad_keys_raise_map_error_naming_file_and_key(tmp_path, key, change):
    y = write_map(tmp_path, IMG, **change)
    with pytest.raises(MapError) as ei:
        load_map(y)
    err = ei.value
    assert isinstance(err, ValueError)
    assert err.field == key
    line = err.one_line()
    assert str(y) in line and key in line and "\n" not in line


def test_bad_files(tmp_path):
    with pytest.raises(MapError, match="not found"):
        load_map(tmp_path / "missing.yaml")
    y = tmp_path / "broken.yaml"
    y.write_text("image: [unclosed\nresolution: 0.05\n")
    with pytest.raises(MapError, match="invalid YAML") as ei:
        load_map(y)
    assert str(y) in ei.value.one_line()
    y.write_text("- just\n- a list\n")
    with pytest.raises(MapError, match="mapping"):
        load_map(y)
    y.write_bytes(b"\xff\xfe\x00binary")
    with pytest.raises(MapError):
        load_map(y)
    # an image file that is not an image
    y = write_map(tmp_path, IMG, name="garbage")
    (tmp_path / "garbage.pgm").write_text("this is not a PGM")
    with pytest.raises(MapError) as ei:
        load_map(y)
    assert ei.value.field == "image" and "cannot decode" in ei.value.one_line()


def test_negate_accepts_bool_and_mode_defaults_to_trinary(tmp_path):
    g = load_map(write_map(tmp_path, IMG, negate="false"))
    assert g.free[0, 0]


def test_save_map_roundtrip(tmp_path):
    g = load_map(write_map(tmp_path, IMG))
    y2 = save_map(g, tmp_path / "copy.yaml")
    g2 = load_map(y2)
    assert np.array_equal(g.occupied, g2.occupied)
    assert np.array_equal(g.free, g2.free)
    assert np.array_equal(g.unknown, g2.unknown)
    assert g2.origin == g.origin and g2.resolution == g.resolution


def test_diem_map(shared_dir):
    y = shared_dir / "maps" / "diem_map.yaml"
    if not y.is_file():
        pytest.skip(f"{y} not present")
    g = load_map(y)
    assert (g.width, g.height) == (2424, 777)
    assert g.origin == pytest.approx((-32.507755, -27.073547))
    # the seed mission's start and goal are on free cells
    assert g.is_free_world(-19.5, 0.0) and g.is_free_world(11.8, -9.81)
    assert 0.1 < g.free.mean() < 0.4 and g.occupied.any() and g.unknown.any()


# ------------------------------------------------------------------ the bundled default map


def test_default_map_is_bundled_and_loads():
    path = default_map_path()
    assert path.is_file() and path.name == "default_map.yaml"
    g = load_map(path)
    assert g.resolution == 0.05
    assert g.width * g.resolution == pytest.approx(30.0)
    assert g.height * g.resolution == pytest.approx(15.0)
    assert g.free.sum() * 0.05 ** 2 > 100.0  # m^2 of floor


def test_default_map_walls_closed():
    g = load_map(default_map_path())
    free = np.pad(g.free, 1)  # outside the image counts as not free
    known_wall = np.pad(g.occupied, 1, constant_values=False)
    h, w = g.free.shape
    for dy in (-1, 0, 1):
        for dx in (-1, 0, 1):
            nb_free = free[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
            nb_wall = known_wall[1 + dy:1 + dy + h, 1 + dx:1 + dx + w]
            # every free cell's 8 neighbours are free or wall: no leak to unknown/outside
            assert np.all(~g.free | nb_free | nb_wall)


def test_default_map_has_loops_and_no_symmetry():
    g = load_map(default_map_path())
    n_free, _ = cv2.connectedComponents(g.free.astype(np.uint8), connectivity=8)
    assert n_free == 2  # one connected floor (+ background label)
    # holes in the floor (non-free islands not touching the border) = independent loops
    n_other, lab = cv2.connectedComponents((~g.free).astype(np.uint8), connectivity=4)
    border = set(np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]])).tolist())
    holes = [k for k in range(1, n_other) if k not in border]
    assert len(holes) >= 3  # two corridor loops + pillars/columns
    f = g.free
    for t in (np.fliplr(f), np.flipud(f), f[::-1, ::-1]):
        assert (t != f).mean() > 0.05


def test_default_map_generator_is_deterministic(tmp_path):
    from planning.make_default_map import main

    assert main(["--out", str(tmp_path / "default_map.yaml")]) == 0
    bundled = default_map_path()
    assert (tmp_path / "default_map.yaml").read_bytes() == bundled.read_bytes()
    assert (tmp_path / "default_map.pgm").read_bytes() == bundled.with_suffix(".pgm").read_bytes()


def test_occupancy_grid_from_arrays():
    occ = np.zeros((3, 5), dtype=bool)
    occ[1, 2] = True
    g = OccupancyGrid.from_occupied(occ, 0.1, origin=(-1.0, 0.0))
    assert g.free.sum() == 14 and not g.unknown.any()
    assert g.is_free_world(-0.95, 0.05) and not g.is_free_world(-0.75, 0.15)
    with pytest.raises(ValueError):
        OccupancyGrid(0.0, (0, 0), occ, ~occ)
    with pytest.raises(ValueError):
        OccupancyGrid(0.1, (0, math.nan), occ, ~occ)
