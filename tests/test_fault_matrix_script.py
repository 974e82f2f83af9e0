"""benchmarks/fault_matrix.py: issue 11's targets over the matrix."""
from __future__ import annotations

from benchmarks.fault_matrix import targets
from mission.bench.batch import BenchResult


def result(*rows):
    return BenchResult("default_map.yaml", 1, 2, [dict(r) for r in rows], 1.0)


OK = {"success": True, "reason": "goal_reached", "cone_violations": 0, "collisions": 0}
FAILED = {"success": False, "reason": "no_legal_path", "cone_violations": 0, "collisions": 0}


def test_all_targets_met_on_a_clean_matrix():
    checks = targets({"none": result(OK, FAILED), "detector_dropout_20": result(*[OK] * 9, FAILED),
                      "false_detections": result(*[OK] * 10)})
    assert [what for what, _ in checks] == ["0 crash in every class", "0 violation in every class",
                                            "0 contact in every class", "success >= 90 % with detector_dropout_20",
                                            "success >= 90 % with false_detections"]
    assert all(ok for _, ok in checks)


def test_a_crash_a_violation_a_contact_or_a_low_rate_is_not_met():
    crash = {**FAILED, "reason": "error", "error": "boom"}
    violation = {**OK, "success": False, "cone_violations": 1}
    contact = {**FAILED, "reason": "collision_stop", "collisions": 1}
    checks = dict(targets({"none": result(crash, violation), "pose_late": result(contact),
                           "detector_dropout_20": result(*[OK] * 8, FAILED, FAILED)}))
    assert checks == {"0 crash in every class": False, "0 violation in every class": False,
                      "0 contact in every class": False, "success >= 90 % with detector_dropout_20": False}


def test_saved_classes_go_into_the_readme_with_their_machine_line(tmp_path, capsys):
    import json

    from benchmarks import fault_matrix
    from mission.bench.faults import matrix_json

    data = json.loads(matrix_json({"none": result(OK, FAILED)}))
    data["none"]["machine"] = "Test CPU, load average 0.1"
    (tmp_path / "none.json").write_text(json.dumps(data))
    readme = tmp_path / "README.md"
    readme.write_text("x\n<!-- faults:begin -->\nold\n<!-- faults:end -->\ny\n")
    assert fault_matrix.main(["--classes", "none", "--save", str(tmp_path), "--readme", str(readme)]) == 0
    text = readme.read_text()
    assert "machine: Test CPU, load average 0.1" in text and "old" not in text
    assert "none" in text and "1/2" in text and "targets: 0 crash in every class: met" in text
    assert "wrote the matrix" in capsys.readouterr().out
