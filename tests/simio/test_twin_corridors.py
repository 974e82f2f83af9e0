"""A silent kidnap in a small building with twin corridors, judged by `cone-mission judge`.

The map (made here): a 12 x 6 m ring of two identical 2 m corridors (south y 0.3-2.3, north
y 3.7-5.7) joined by two identical halls, thin walls, unknown space behind them. Both corridors
seen from inside are the same (the north one is the south one shifted by 3.4 m; the whole ring
is its own copy turned by 180 deg), so the one thing that tells the twins apart is an alcove
in the east hall's east wall (``ALCOVE``). The mission: from the east of the south corridor
westwards through a gate, round by the west hall to the north-west corner; at 20 s, just past
the gate, the robot is moved silently to the same spot of the north corridor -- the twin of
where it was. Nothing but the scan can tell; health cannot until the views differ (the west
hall is seen differently from the two corridors), and a re-initialisation around the estimate
it had finds the look-alike in the wrong corridor. The mission must notice from localization
health alone, go local first and global when that fails, never report "relocalized" at the
wrong twin, and finish clean; without the alcove no honest localizer can tell the twins apart,
and the mission must end ``localization_lost`` instead of committing to either.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from behaviours.config import RelocalizeConfig
from mission.cli import main as cli_main
from mission.judge import TRAJECTORY_HEADER, read_csv_table
from planning.maps import OccupancyGrid, save_map

RES = 0.05
RING = (0.3, 0.3, 11.7, 5.7)          # free space of the ring (xmin, ymin, xmax, ymax), m
BLOCK = (2.3, 2.3, 9.7, 3.7)          # the block between the corridors
ALCOVE = (11.65, 2.0, 13.3, 4.0)      # the distinguishing feature, off the east hall
WALL_M = 0.1
BAD_M = 0.5                           # an estimate this far off is wrong ...
LIE_S = 5.0                           # ... and a "relocalized" followed by this long of it a lie
KIDNAP_AT = 20.0

SCENARIO = f"""\
map: twins.yaml
start: [9.0, 1.3, 180.0]
goal: [1.2, 4.7, 90.0]
cones:
  - [6.0, 0.7, red]       # gate across the south corridor, legal westwards
  - [6.0, 1.9, yellow]
  - [4.0, 4.7, yellow]    # single cone in the north corridor: keep it on the right
kidnaps:
  - {{at: {KIDNAP_AT}, to: [5.1, 4.8, 167.0], sensed: false}}   # the south corridor's twin spot
time_limit: 240
seed: 3
"""


def twin_corridors(path: Path, alcove: bool = True) -> Path:
    """Write the twin-corridor ring (see the module doc) as a Nav2 map; returns the YAML."""
    ox, oy = -0.2, -0.2
    w, h = int(round(14.0 / RES)), int(round(6.4 / RES))
    x, y = np.meshgrid(ox + (np.arange(w) + 0.5) * RES, oy + (np.arange(h) + 0.5) * RES)

    def box(b):
        return (x > b[0]) & (x < b[2]) & (y > b[1]) & (y < b[3])

    free = box(RING) & ~box(BLOCK)
    if alcove:
        free |= box(ALCOVE)
    k = int(round(WALL_M / RES))
    near = free.copy()
    for dy in range(-k, k + 1):
        for dx in range(-k, k + 1):
            near |= np.roll(np.roll(free, dy, axis=0), dx, axis=1)
    occupied = near & ~free
    return save_map(OccupancyGrid(RES, (ox, oy), occupied, free, source="twins"), path)


def events_of(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines() if line]


def position_error(run: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(t, error of the estimate's position against the true one (m), true trajectory)."""
    traj = read_csv_table(run / "trajectory.csv", TRAJECTORY_HEADER)
    lines = (run / "estimate.csv").read_text().splitlines()[1:]
    est = np.array([[float(v) if v else math.nan for v in line.split(",")] for line in lines])
    assert np.allclose(est[:, 0], traj[:, 0])
    return traj[:, 0], np.hypot(est[:, 1] - traj[:, 1], est[:, 2] - traj[:, 2]), traj


def longest_wrong_after(t: np.ndarray, err: np.ndarray, at: float) -> float:
    """Longest stretch (s) with the error above BAD_M that starts at time ``at`` or later."""
    worst, since = 0.0, None
    for ti, e in zip(t[t >= at], err[t >= at]):
        if e > BAD_M:
            since = ti if since is None else since
            worst = max(worst, ti - since)
        else:
            since = None
    return worst


def run_mission(tmp_path: Path, capsys, alcove: bool) -> tuple[Path, dict]:
    twin_corridors(tmp_path / "twins.yaml", alcove=alcove)
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(SCENARIO)
    out = tmp_path / "run"
    cli_main(["sim", str(scenario), "--out", str(out), "--json", "--quiet"])
    return out, json.loads(capsys.readouterr().out)


def test_the_map_is_twins_but_for_the_alcove(tmp_path):
    from planning.maps import load_map

    grid = load_map(twin_corridors(tmp_path / "twins.yaml", alcove=False))
    # the ring is its own copy turned by 180 deg about its centre ...
    occ = grid.occupied[:, :int(round(12.4 / RES))]  # x from -0.2 to 12.2 m: centred on the ring
    assert np.array_equal(occ, np.flip(occ, axis=(0, 1)))
    # ... and the corridors are one another shifted by 3.4 m (68 cells), walls included
    iy0, iy1 = int(round((0.0 - grid.origin[1]) / RES)), int(round((2.6 - grid.origin[1]) / RES))
    ix0, ix1 = int(round((3.0 - grid.origin[0]) / RES)), int(round((9.0 - grid.origin[0]) / RES))
    assert np.array_equal(occ[iy0:iy1, ix0:ix1], occ[iy0 + 68:iy1 + 68, ix0:ix1])
    with_alcove = load_map(twin_corridors(tmp_path / "alcove.yaml"))
    differs = np.argwhere(with_alcove.occupied != grid.occupied)
    xs = grid.origin[0] + (differs[:, 1] + 0.5) * RES
    assert len(differs) and xs.min() > ALCOVE[0] - 2 * WALL_M, "the alcove is the only difference"


def test_a_silent_kidnap_into_the_twin_corridor_is_noticed_and_not_believed(tmp_path, capsys):
    out, summary = run_mission(tmp_path, capsys, alcove=True)
    assert summary["success"] is True and summary["reason"] == "goal_reached", summary
    assert summary["collisions"] == 0 and summary["cone_violations"] == 0
    assert summary["kidnaps"] == 1 and summary["gates_passed"] == summary["gates_total"] == 1
    assert cli_main(["judge", str(out)]) == 0, "cone-mission judge: clean"
    ev = events_of(out)
    t, err, traj = position_error(out)
    assert err[(t > KIDNAP_AT + 0.1) & (t < KIDNAP_AT + 1.0)].min() > 3.0, "set down in the other corridor"
    # noticed from the health alone (nothing sensed it)
    assert [e["kind"] for e in ev if e["type"] == "kidnap_detected"] == ["silent"]
    # local first (around the estimate it had), global once that failed
    modes = [e["mode"] for e in ev if e["type"] == "relocalization_started"]
    assert modes[0] == "around" and "global" in modes, modes
    # the look-alike near the estimate was never believed: every "relocalized" is true
    relocalized = [e for e in ev if e["type"] == "relocalized"]
    assert relocalized, "relocalized at all"
    for e in relocalized:
        assert longest_wrong_after(t, err, e["t"]) <= LIE_S, f"a lie: {e}"
    first = relocalized[0]["t"]
    assert err[t >= first].max() < 0.3, "right for the rest of the mission"
    assert math.hypot(traj[-1, 1] - 1.2, traj[-1, 2] - 4.7) < 0.5


def test_without_the_alcove_the_twins_are_never_told_apart_and_the_mission_says_so(tmp_path, capsys):
    out, summary = run_mission(tmp_path, capsys, alcove=False)
    assert summary["success"] is False and summary["reason"] == "localization_lost", summary
    assert summary["collisions"] == 0 and summary["cone_violations"] == 0
    ev = events_of(out)
    assert [e["kind"] for e in ev if e["type"] == "kidnap_detected"] == ["silent"]
    assert "global" in [e["mode"] for e in ev if e["type"] == "relocalization_started"]
    assert not [e for e in ev if e["type"] == "relocalized"], "committed to a twin"
    started = next(e["t"] for e in ev if e["type"] == "relocalize_start")
    lost = [e for e in ev if e["type"] == "localization_lost" and "attempts" in e]
    assert lost and lost[0]["t"] - started <= RelocalizeConfig().time_limit_s + 1.0, "bounded in time"
