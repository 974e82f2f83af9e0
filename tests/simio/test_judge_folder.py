"""The judge of a run folder: incomplete runs (exit 3), the map's checksum, CSV errors in its own words."""
from __future__ import annotations

import json

import numpy as np
import pytest

from mission.cli import main as cli_main
from mission.judge import judge_folder, map_checksum
from planning.maps import OccupancyGrid, load_map, save_map
from tests.simio.test_runfolder import record, scenario


@pytest.fixture
def finished(tmp_path, tmp_map, room, line):
    out = tmp_path / "run"
    record(out, scenario(tmp_map), room, line([(0.0, 0.0), (8.0, 0.0)]))
    return out


def _summary(out, **changes):
    path = out / "summary.json"
    data = json.loads(path.read_text())
    data.update(changes)
    path.write_text(json.dumps(data))


def test_a_finished_clean_run_is_clean(finished, capsys):
    assert cli_main(["judge", str(finished)]) == 0
    assert "CLEAN" in capsys.readouterr().out


def test_an_interrupted_run_is_incomplete_never_clean(finished, capsys):
    _summary(finished, reason="interrupted", success=False)
    verdict = judge_folder(finished)
    assert verdict.incomplete and not verdict.clean
    assert cli_main(["judge", str(finished)]) == 3
    out = capsys.readouterr().out
    assert "INCOMPLETE" in out and "interrupted" in out and "CLEAN (" not in out
    assert cli_main(["judge", str(finished), "--json"]) == 3
    data = json.loads(capsys.readouterr().out)
    assert data["clean"] is False and data["complete"] is False and "interrupted" in data["incomplete"]


def test_a_run_without_summary_is_incomplete(finished, capsys):
    (finished / "summary.json").unlink()
    assert cli_main(["judge", str(finished)]) == 3
    assert "did not finish" in capsys.readouterr().out


def test_a_header_only_trajectory_is_incomplete(finished, capsys):
    (finished / "trajectory.csv").write_text("t,x,y,yaw\n")
    assert cli_main(["judge", str(finished)]) == 3
    assert "no sample" in capsys.readouterr().out
    (finished / "trajectory.csv").write_text("")  # not even the header: a bad folder
    assert cli_main(["judge", str(finished)]) == 2


def test_a_half_written_last_row_of_an_unfinished_run_is_dropped(finished, capsys):
    (finished / "summary.json").unlink()
    path = finished / "trajectory.csv"
    path.write_text(path.read_text() + "12.3,4.5")  # killed while writing this row
    assert cli_main(["judge", str(finished)]) == 3
    assert "INCOMPLETE" in capsys.readouterr().out


def test_a_truncated_row_is_named_in_our_words(finished, capsys):
    path = finished / "trajectory.csv"
    rows = path.read_text().splitlines()
    rows[5] = rows[5][:6]
    path.write_text("\n".join(rows) + "\n")
    assert cli_main(["judge", str(finished)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "trajectory.csv:6" in err and "truncated" in err
    for numpy_words in ("could not convert", "usecols", "loadtxt", "Wrong number"):
        assert numpy_words not in err
    rows[5] = "1.0,abc,2.0,0.0"
    path.write_text("\n".join(rows) + "\n")
    assert cli_main(["judge", str(finished)]) == 2
    assert "'abc' is not a number" in capsys.readouterr().err


def test_the_map_checksum_is_checked(finished, tmp_map, room, capsys):
    _summary(finished, map_sha256=map_checksum(load_map(tmp_map)))
    assert cli_main(["judge", str(finished)]) == 0
    capsys.readouterr()
    occ = np.array(room.occupied)
    occ[60, 100:140] = True  # a new wall: the run's contacts would be wrong against this map
    save_map(OccupancyGrid.from_occupied(occ, room.resolution, room.origin), tmp_map)
    assert cli_main(["judge", str(finished)]) == 2
    err = capsys.readouterr().err
    assert "differs from the one the run was recorded on" in err and len(err.strip().splitlines()) == 1


def test_the_checksum_is_of_the_map_not_its_file(room, tmp_path):
    a = load_map(save_map(room, tmp_path / "a.yaml"))
    b = load_map(save_map(room, tmp_path / "sub_b.yaml"))
    assert map_checksum(a) == map_checksum(b) == map_checksum(room)
    shifted = OccupancyGrid.from_occupied(np.array(room.occupied), room.resolution, (0.0, 0.0))
    assert map_checksum(shifted) != map_checksum(room)
