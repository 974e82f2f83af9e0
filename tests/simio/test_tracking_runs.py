"""Simulated runs with gate tracks and MCL: the run folder records the estimate, the particle
clouds and the tracks; run_scenario's stop hook; the DIEM mission with a silent kidnap."""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from mission.judge import TRAJECTORY_HEADER, read_csv_table
from mission.runfolder import ESTIMATE_HEADER, RunRecorder
from mission.scenario import default_scenario, load_scenario
from mission.sim.run import RunOptions, run_scenario
from planning.geometry import Pose2D

DATA = Path(__file__).resolve().parent / "data"


def events_of(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "events.jsonl").read_text().splitlines() if line]


def estimate_of(run: Path) -> np.ndarray:
    lines = (run / "estimate.csv").read_text().splitlines()
    assert lines[0] == ESTIMATE_HEADER
    return np.array([[float(v) if v else math.nan for v in line.split(",")] for line in lines[1:]])


@pytest.fixture(scope="module")
def kidnap_run(tmp_path_factory):
    """The default mission up to a few seconds after its sensed kidnap (40 s, set down at 43 s)."""
    import mission.runfolder as rf

    out = tmp_path_factory.mktemp("kidnap")
    clouds = []
    original = rf.RunRecorder.record_particles

    def spy(self, t, label, particles):
        clouds.append((t, label, np.asarray(particles).shape))
        return original(self, t, label, particles)

    rf.RunRecorder.record_particles = spy
    try:
        summary = run_scenario(default_scenario(), RunOptions(out_dir=out, stop_when=lambda backend: backend.time >= 47.0))
    finally:
        rf.RunRecorder.record_particles = original
    return summary, out, clouds


def test_stop_when_ends_the_run_with_reason_stopped(kidnap_run):
    summary, out, _ = kidnap_run
    assert summary["reason"] == "stopped" and not summary["success"]
    assert summary["sim_time_s"] == pytest.approx(47.0, abs=0.051)
    assert json.loads((out / "summary.json").read_text())["reason"] == "stopped"


def test_the_estimate_is_recorded_beside_the_true_pose(kidnap_run):
    _, out, _ = kidnap_run
    traj = read_csv_table(out / "trajectory.csv", TRAJECTORY_HEADER)
    est = estimate_of(out)
    assert len(est) == len(traj) and np.allclose(est[:, 0], traj[:, 0])
    err = np.hypot(est[:, 1] - traj[:, 1], est[:, 2] - traj[:, 2])
    t = est[:, 0]
    assert err[t < 40.0].max() < 0.2, "MCL tracks the start of the mission"
    assert err[(t > 43.05) & (t < 43.3)].min() > 3.0, "set down far away: the estimate is still where it was"
    assert err[t > 46.0].max() < 0.2, "relocalized"
    localized = est[:, 5]
    assert set(np.unique(localized)) == {0.0, 1.0}
    assert not localized[(t > 43.6) & (t < 44.0)].any(), "not localized while relocalizing"
    assert np.all((est[:, 4] >= 0.0) & (est[:, 4] <= 1.0))


def test_particle_clouds_at_kidnap_reinitialisation_and_recovery(kidnap_run):
    _, out, clouds = kidnap_run
    labels = [label for _, label, _ in clouds]
    assert labels == ["kidnap", "reinit", "recovered"]
    times = [t for t, _, _ in clouds]
    assert times[0] == pytest.approx(40.0, abs=0.06) and 43.0 < times[1] < times[2] < 47.0
    assert all(shape[0] >= 100 and shape[1] >= 2 for _, _, shape in clouds)
    ev = events_of(out)
    relocalized = [e for e in ev if e["type"] == "relocalized" and "time_to_converge_s" in e]
    assert len(relocalized) == 1 and relocalized[0]["t"] == pytest.approx(times[2], abs=0.051)
    assert 0.0 < relocalized[0]["time_to_converge_s"] < 3.5


def test_gate_track_events_confirmed_passed_and_cleared(kidnap_run):
    _, out, _ = kidnap_run
    tracks = [e for e in events_of(out) if e["type"] == "gate_track"]
    kinds = [e["event"] for e in tracks]
    assert "confirmed" in kinds and "passed" in kinds and "cleared" in kinds
    passed = next(e for e in tracks if e["event"] == "passed")
    # gate 1 of the default mission: cones (11.0, 13.5) and (11.0, 12.5), legal eastwards
    assert passed["target"][0] == pytest.approx(11.0, abs=0.3) and passed["target"][1] == pytest.approx(13.0, abs=0.3)
    assert abs(passed["direction"]) < 0.2 and passed["through"] is True
    cleared = next(e for e in tracks if e["event"] == "cleared")
    assert 40.0 <= cleared["t"] < 40.5 and cleared["kept"] == 1, "the passed gate survives the kidnap"


def test_mission_png_draws_clouds_and_tracks(tmp_path, room):
    import cv2

    from mission.scenario import Scenario
    scenario = Scenario(start=Pose2D(0.0, 0.0, 0.0), goal=Pose2D(9.0, 0.0, 0.0))

    def draw(name, clouds, gate_events):
        rec = RunRecorder(tmp_path / name, scenario, room)
        for k in range(50):
            rec.record_step(0.1 * k, Pose2D(0.1 * k, 0.0, 0.0), Pose2D(0.1 * k, 0.05, 0.0))
        for t, label, pts in clouds:
            rec.record_particles(t, label, pts)
        for e in gate_events:
            rec.record_event(e)
        rec.finish({"success": True, "reason": "goal_reached"})
        return cv2.imread(str(tmp_path / name / "mission.png")).astype(int)

    rng = np.random.default_rng(0)
    cloud = np.column_stack([rng.normal(6.0, 0.3, 2000), rng.normal(1.5, 0.3, 2000), np.zeros(2000)])
    gate = [{"t": 1.0, "type": "gate_track", "event": "confirmed", "id": 7, "kind": "gate", "target": [3.0, -1.5],
             "direction": 0.0, "n_obs": 2},
            {"t": 2.0, "type": "gate_track", "event": "passed", "id": 7, "kind": "gate", "target": [3.0, -1.5],
             "direction": 0.0, "n_obs": 9}]
    plain = draw("plain", [], [])
    with_cloud = draw("cloud", [(1.0, "kidnap", cloud)], [])
    with_track = draw("track", [], gate)
    assert plain.shape == with_cloud.shape == with_track.shape
    changed = np.argwhere(np.any(with_cloud != plain, axis=2))
    assert len(changed) > 50, "the cloud is drawn"
    tracked = np.argwhere(np.any(with_track != plain, axis=2))
    assert len(tracked) > 20, "the passed track is drawn"
    # each change lies where it was drawn: the cloud north-east of the track
    assert np.median(changed[:, 1]) > np.median(tracked[:, 1]) and np.median(changed[:, 0]) < np.median(tracked[:, 0])
    est = estimate_of(tmp_path / "plain")
    assert len(est) == 50 and est[3, 2] == pytest.approx(0.05)
    assert np.isnan(est[:, 4:]).all(), "a bare pose has no health or verdict"


@pytest.fixture(scope="module")
def diem_silent():
    from tests.conftest import SHARED
    if not (SHARED / "maps" / "diem_map.yaml").is_file():
        pytest.skip(f"shared data not found at {SHARED} (only present beside the project's CI checkout)")
    return load_scenario(DATA / "diem_silent_kidnap.yaml")


def test_diem_mission_with_a_silent_kidnap_succeeds_without_violations(diem_silent, tmp_path):
    s = diem_silent
    assert len(s.kidnaps) == 1 and not s.kidnaps[0].sensed
    summary = run_scenario(s, RunOptions(out_dir=tmp_path))
    assert summary["success"] is True and summary["reason"] == "goal_reached", summary
    assert summary["collisions"] == 0 and summary["cone_violations"] == 0
    assert summary["gates_passed"] >= 3 and summary["kidnaps"] == 1
    ev = events_of(tmp_path)
    detected = [e for e in ev if e["type"] == "kidnap_detected"]
    assert [e["kind"] for e in detected] == ["silent"], "noticed from the health alone"
    assert detected[0]["t"] - s.kidnaps[0].at < 5.0, "within a few seconds"
    assert any(e["type"] == "relocalized" for e in ev)
    assert sum(1 for e in ev if e["type"] == "gate_track" and e["event"] == "passed") >= 3
    traj = read_csv_table(tmp_path / "trajectory.csv", TRAJECTORY_HEADER)
    est = estimate_of(tmp_path)
    err = np.hypot(est[:, 1] - traj[:, 1], est[:, 2] - traj[:, 2])
    assert err[est[:, 0] > s.kidnaps[0].at + 20.0].max() < 0.3, "relocalized for the rest of the mission"
    assert math.hypot(traj[-1, 1] - s.goal.x, traj[-1, 2] - s.goal.y) < 0.5
