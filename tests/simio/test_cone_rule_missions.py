"""Whole missions, judged by `cone-mission judge`: a slalom of single cones driven as a weave,
and a reversed gate (a one-way door) whose detour keeps every cone's rule."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from mission.cli import main as cli_main
from planning.maps import OccupancyGrid, save_map

DATA = Path(__file__).resolve().parent / "data"


def judged(out: Path, capsys) -> dict:
    capsys.readouterr()
    rc = cli_main(["judge", "--json", str(out)])
    verdict = json.loads(capsys.readouterr().out)
    return {"rc": rc, **verdict}


def run(scenario: Path, out: Path, capsys, *extra: str) -> dict:
    rc = cli_main(["sim", str(scenario), "--out", str(out), "--json", "--quiet", *extra])
    summary = json.loads(capsys.readouterr().out)
    summary["rc"] = rc
    return summary


def side_of_cone(traj: np.ndarray, cx: float, cy: float) -> float:
    """Where the true trajectory goes by the cone: +1 north of it, -1 south (map frame)."""
    k = int(np.argmin(np.hypot(traj[:, 1] - cx, traj[:, 2] - cy)))
    return float(np.sign(traj[k, 2] - cy))


def test_a_slalom_of_four_single_cones_is_driven_as_a_weave(tmp_path, capsys):
    out = tmp_path / "slalom"
    summary = run(DATA / "default_slalom.yaml", out, capsys)
    assert summary["success"] and summary["reason"] == "goal_reached", summary
    assert summary["cone_violations"] == 0 and summary["collisions"] == 0
    verdict = judged(out, capsys)
    assert verdict["rc"] == 0
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    # eastwards: red (keep left) passed on its south, yellow (keep right) on its north
    sides = [side_of_cone(traj, x, 13.0) for x in (11.0, 13.0, 15.0, 17.0)]
    assert sides == [-1.0, 1.0, -1.0, 1.0]
    # never a gate: the tracks of the four cones stay single cones
    events = [json.loads(line) for line in (out / "events.jsonl").read_text().splitlines()]
    kinds = {e["id"]: e["kind"] for e in events if e["type"] == "gate_track"}
    assert kinds and set(kinds.values()) == {"single"}


def ring_map(path: Path) -> Path:
    """A 10 x 6 m ring of 1.85 m corridors round a 6 x 2 m block, with notches and a pillar."""
    res = 0.05
    w, h = int(10.0 / res), int(6.0 / res)
    x, y = np.meshgrid((np.arange(w) + 0.5) * res, (np.arange(h) + 0.5) * res)
    free = (x > 0.15) & (x < 9.85) & (y > 0.15) & (y < 5.85)
    free &= ~((x > 2.0) & (x < 8.0) & (y > 2.0) & (y < 4.0))
    for x0, y0, x1, y1 in ((3.0, 0.0, 3.4, 0.45), (6.5, 5.6, 7.3, 6.0), (0.0, 2.6, 0.5, 3.1),
                           (9.4, 1.0, 10.0, 1.3), (7.0, 0.0, 7.2, 0.3)):
        free &= ~((x > x0) & (x < x1) & (y > y0) & (y < y1))
    free &= ~((x - 1.0) ** 2 + (y - 1.0) ** 2 < 0.2 ** 2)
    return save_map(OccupancyGrid.from_occupied(~free, res, (0.0, 0.0)), path)


def test_a_reversed_gate_is_detoured_round_keeping_every_cone_on_its_side(tmp_path, capsys):
    ring_map(tmp_path / "ring.yaml")
    scenario = tmp_path / "reversed.yaml"
    scenario.write_text(
        "map: ring.yaml\n"
        "start: [3.0, 5.0, 0.0]\n"
        "goal: [7.5, 5.0, 0.0]\n"
        "cones:\n"
        "  - [5.0, 5.75, yellow]   # a gate across the north corridor, legal westwards only\n"
        "  - [5.0, 4.25, red]\n"
        "  - [5.0, 1.0, red]       # on the detour, going east: keep it on the left\n"
        "  - [9.0, 3.0, yellow]    # going north: keep it on the right\n"
        "time_limit: 300\nseed: 4\n")
    out = tmp_path / "run"
    # truth localization: this scenario is about the planner's rules, not about MCL
    summary = run(scenario, out, capsys, "--localization", "truth")
    assert summary["success"] and summary["reason"] == "goal_reached", summary
    assert summary["cone_violations"] == 0 and summary["collisions"] == 0
    verdict = judged(out, capsys)
    assert verdict["rc"] == 0 and verdict.get("gates_reversed", 0) == 0
    traj = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    # the detour: west, round the block by the south corridor (south of the red cone) and up
    # the east side (west of the yellow cone); the door's line x = 5 is never crossed up north
    a, b = traj[:-1], traj[1:]
    crossed = (a[:, 2] > 4.0) & (b[:, 2] > 4.0) & (a[:, 1] < 5.0) & (b[:, 1] >= 5.0)
    assert not crossed.any()
    assert side_of_cone(traj, 5.0, 1.0) == -1.0
    k = int(np.argmin(np.hypot(traj[:, 1] - 9.0, traj[:, 2] - 3.0)))
    assert traj[k, 1] < 9.0
