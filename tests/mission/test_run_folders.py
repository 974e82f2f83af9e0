"""Run folders you can trust: never overwritten silently, one run per folder, complete after
SIGINT / SIGTERM (reason interrupted, judged incomplete), honest wall times."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

import pytest

from mission.runguard import claim_run_folder
from planning.errors import InputError
from tests.conftest import ROOT
from tests.simio.test_scenario_check import GATE_EAST, _split_room


# ------------------------------------------------------------------------ claiming a folder
def test_a_new_or_empty_folder_is_written_directly(tmp_path):
    with claim_run_folder(tmp_path / "new") as f:
        assert f.write_dir == f.target == tmp_path / "new" and f.target.is_dir()
        assert (tmp_path / ".new.lock").read_text().strip() == str(os.getpid())
    assert not (tmp_path / ".new.lock").exists()
    (tmp_path / "empty").mkdir()
    with claim_run_folder(tmp_path / "empty") as f:
        assert f.write_dir == tmp_path / "empty"


def test_a_folder_with_files_is_refused_without_force(tmp_path):
    old = tmp_path / "run"
    old.mkdir()
    (old / "summary.json").write_text("{}")
    with pytest.raises(InputError, match="--force"):
        claim_run_folder(old)
    assert not (tmp_path / ".run.lock").exists()


def test_force_replaces_at_commit_and_a_dead_run_leaves_the_old_folder_whole(tmp_path):
    old = tmp_path / "run"
    old.mkdir()
    (old / "summary.json").write_text("old")
    (old / "mission.png").write_text("old picture")
    f = claim_run_folder(old, force=True)
    assert f.write_dir != old and f.write_dir.parent == tmp_path
    (f.write_dir / "scenario.yaml").write_text("new")
    assert (old / "summary.json").read_text() == "old"  # untouched while the run goes on
    f.release()  # the run died before commit
    assert sorted(p.name for p in old.iterdir()) == ["mission.png", "summary.json"]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    with claim_run_folder(old, force=True) as f:
        (f.write_dir / "summary.json").write_text("new")
        f.commit()
    assert sorted(p.name for p in old.iterdir()) == ["summary.json"]
    assert (old / "summary.json").read_text() == "new"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]  # no lock, no temporary left


def test_a_second_run_in_the_same_folder_is_stopped_by_the_lock(tmp_path):
    with claim_run_folder(tmp_path / "run"):
        child = subprocess.run(
            [sys.executable, "-c", "import sys; from mission.runguard import claim_run_folder\n"
             "from planning.errors import InputError\n"
             f"try:\n    claim_run_folder(__import__('pathlib').Path({str(tmp_path / 'run')!r}), force=True)\n"
             "except InputError as e:\n    print(e.one_line()); sys.exit(2)"],
            capture_output=True, text=True, cwd=ROOT, timeout=60)
        assert child.returncode == 2 and f"pid {os.getpid()}" in child.stdout and "another run" in child.stdout


def test_a_dead_owners_lock_is_taken_over(tmp_path):
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    (tmp_path / ".run.lock").write_text(f"{dead.pid}\n")
    with claim_run_folder(tmp_path / "run") as f:
        assert f.target.is_dir()


def test_the_default_folder_gets_a_fresh_name_each_run(tmp_path):
    base = tmp_path / "runs" / "default-seed7"
    names = []
    for _ in range(3):
        with claim_run_folder(None, default=base) as f:
            (f.write_dir / "summary.json").write_text("{}")
            names.append(f.target.name)
    assert names == ["default-seed7", "default-seed7-2", "default-seed7-3"]


# ------------------------------------------------------------------------ through the CLI
@pytest.fixture(scope="module")
def short_scenario(tmp_path_factory):
    from planning.maps import save_map
    folder = tmp_path_factory.mktemp("short")
    map_file = save_map(_split_room(), folder / "split.yaml")
    path = folder / "short.yaml"
    path.write_text(f"map: {map_file}\nstart: [0, 0, 0]\ngoal: [8, 0, 0]\ncones:\n{GATE_EAST}time_limit: 120\n")
    return path


def sim(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "mission.cli", "sim", *args], capture_output=True, text=True,
                          cwd=ROOT, timeout=timeout)


def test_cli_refuses_an_existing_run_folder_and_replaces_it_with_force(short_scenario, tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    (out / "stale.txt").write_text("from an older run")
    done = sim(str(short_scenario), "--out", str(out), "--quiet", "--localization", "truth")
    assert done.returncode == 2 and "--force" in done.stderr and len(done.stderr.strip().splitlines()) == 1
    assert (out / "stale.txt").exists()
    done = sim(str(short_scenario), "--out", str(out), "--quiet", "--localization", "truth", "--force", "--json")
    assert done.returncode == 0, done.stderr[-1500:]
    assert not (out / "stale.txt").exists() and (out / "summary.json").is_file()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["success"] is True and len(summary["map_sha256"]) == 64
    assert summary["wall_time_s"] >= summary["loop_wall_time_s"] > 0.0  # loading, judging, drawing counted
    assert f"run folder: {out}" in done.stderr
    assert [p.name for p in tmp_path.iterdir()] == ["run"]


def interrupt(scenario, out, signum, after_s=1.0):
    """Start a paced run, send ``signum`` once it is under way; (returncode, stdout, stderr)."""
    proc = subprocess.Popen([sys.executable, "-m", "mission.cli", "sim", str(scenario), "--out", str(out),
                             "--realtime", "4", "--localization", "truth"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, cwd=ROOT)
    deadline = time.monotonic() + 120
    while not (out / "ticks.jsonl").is_file() or (out / "ticks.jsonl").stat().st_size == 0:
        assert time.monotonic() < deadline and proc.poll() is None, "the run never started"
        time.sleep(0.1)
    time.sleep(after_s)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=120)
    return proc.returncode, stdout, stderr


@pytest.mark.parametrize("signum, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_an_interrupted_run_leaves_a_complete_record_judged_incomplete(short_scenario, tmp_path, signum, status):
    out = tmp_path / "run"
    code, stdout, stderr = interrupt(short_scenario, out, signum)
    assert code == status, stderr[-1500:]
    assert "Traceback" not in stderr and "INTERRUPTED" in stdout
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reason"] == "interrupted" and summary["success"] is False
    assert (out / "mission.png").stat().st_size > 0
    rows = (out / "trajectory.csv").read_text().splitlines()
    assert rows[0] == "t,x,y,yaw" and len(rows) > 10
    assert abs(float(rows[-1].split(",")[0]) - summary["sim_time_s"]) < 0.06
    for line in (out / "ticks.jsonl").read_text().splitlines():
        json.loads(line)  # every record whole
    ends = [e for e in map(json.loads, (out / "events.jsonl").read_text().splitlines()) if e["type"] == "mission_end"]
    assert ends == [{"t": ends[0]["t"], "type": "mission_end", "success": False, "reason": "interrupted"}]
    judged = subprocess.run([sys.executable, "-m", "mission.cli", "judge", str(out)], capture_output=True,
                            text=True, cwd=ROOT, timeout=120)
    assert judged.returncode == 3 and "INCOMPLETE" in judged.stdout
    assert not (tmp_path / ".run.lock").exists()


def _signal_while_starting(monkeypatch, signum):
    """Make the CLI receive ``signum`` while it is still building its parser (imports)."""
    from mission import cli
    real = cli.build_parser

    def build():
        os.kill(os.getpid(), signum)
        return real()
    monkeypatch.setattr(cli, "build_parser", build)
    return cli


def test_a_signal_while_the_cli_starts_still_gives_a_complete_record(monkeypatch, short_scenario, tmp_path,
                                                                      capsys):
    cli = _signal_while_starting(monkeypatch, signal.SIGTERM)
    out = tmp_path / "run"
    assert cli.main(["sim", str(short_scenario), "--out", str(out), "--quiet", "--localization", "truth"]) == 143
    summary = json.loads((out / "summary.json").read_text())
    assert summary["reason"] == "interrupted" and summary["sim_time_s"] == 0.0
    assert (out / "mission.png").is_file() and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_other_commands_keep_the_usual_signal_behaviour(monkeypatch, capsys):
    cli = _signal_while_starting(monkeypatch, signal.SIGTERM)
    assert cli.main(["tree"]) == 143  # came before it ran: it does not run
    assert capsys.readouterr().out == ""
    monkeypatch.undo()
    from mission import cli as plain
    assert plain.main(["tree"]) == 0 and signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_tree_of_a_killed_run_skips_its_half_written_last_record(tmp_path, capsys):
    from mission.cli import main
    record = {"t": 0.1, "tick": 1, "status": {"mission": "RUNNING"}, "active_branch": "final goal"}
    (tmp_path / "ticks.jsonl").write_text(json.dumps(record) + "\n" + '{"t": 0.2, "tick": 2, "sta')
    assert main(["tree", "--run", str(tmp_path)]) == 0
    assert "tick 1 at t = 0.1 s" in capsys.readouterr().err
    (tmp_path / "ticks.jsonl").write_text('{"t": 0.2, "ti\n' + json.dumps(record) + "\n")
    assert main(["tree", "--run", str(tmp_path)]) == 2  # a broken record in the middle is an error
    assert "ticks.jsonl:1" in capsys.readouterr().err


def test_every_new_plan_is_recorded_even_where_python_reuses_the_old_ones_id():
    """The recording keeps the last plan it recorded: a plan dropped (freed) at the end of a
    navigation and the next one made at the same address (same id()) was once taken for the
    old one and left out of mission.png (which then depended on the allocator)."""
    import types

    import numpy as np

    from mission.sim.run import _Recording

    class Recorder:
        def __init__(self):
            self.plans = []

        def record_step(self, *args):
            pass

        def record_plan(self, t, plan):
            self.plans.append((t, plan.copy()))

    from planning.geometry import Pose2D

    backend = types.SimpleNamespace(localizer=None, time=0.0, true_pose=Pose2D(0.0, 0.0, 0.0), last_scan=None,
                                    current_plan=None, obstacle_states=lambda: [],
                                    pose_estimate=lambda: None, drain_events=lambda: [])
    recorder = Recorder()
    recording = _Recording(backend, recorder)
    for k in range(20):
        backend.time = float(k)
        backend.current_plan = np.array([[float(k), 0.0], [float(k), 1.0]])
        recording.after_step()
        recording.after_step()  # the same plan: not recorded again
        backend.current_plan = None  # the goal is reached: the plan is dropped (freed)
        recording.after_step()
    assert [t for t, _ in recorder.plans] == [float(k) for k in range(20)]
    assert all(p[0, 0] == t for t, p in recorder.plans)
