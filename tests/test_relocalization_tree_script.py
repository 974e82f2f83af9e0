"""benchmarks/bench_relocalization_tree.py: its README tables and their target checks."""
from __future__ import annotations

import sys

import pytest

from tests.conftest import ROOT

sys.path.insert(0, str(ROOT / "benchmarks"))
from benchmarks import bench_relocalization_tree as brt  # noqa: E402


def kidnap_result(name, rate, lies=0, target=0.95):
    return {"map": name, "trials": 100, "sensed": 50, "rate": rate, "within_s": 30.0, "target": target,
            "exceptions": 0, "undetected": 0, "gave_up": 1, "lies": lies, "contact": 0,
            "time_median": 1.2, "time_p90": 1.6, "time_max": 6.3, "noticed_median": 0.8, "noticed_max": None}


def test_kidnap_table_and_checks():
    table, checks = brt.readme_table("mixed", [kidnap_result("default", 1.0),
                                               kidnap_result("diem", 0.85, lies=1, target=0.90)])
    assert table.splitlines()[0] == "| | default | diem |"
    assert "| time median / p90 / max (s) | 1.2 / 1.6 / 6.3 | 1.2 / 1.6 / 6.3 |" in table
    assert "| silent kidnap noticed after, median / max (s) | 0.8 / - | 0.8 / - |" in table
    assert "| relocalized in time | 100 % within 30 s (target >= 95 %) | 85 % within 30 s (target >= 90 %) |" in table
    assert dict(checks) == {"default: relocalized >= 95 %": True, "diem: relocalized >= 90 %": False,
                            "default: 0 lies": True, "diem: 0 lies": False}


def test_person_table_counts_false_losses(tmp_path, monkeypatch):
    rows = [{"map": "default", "trials": 50, "false_lost": 0, "contact": 0, "min_health_median": 0.81,
             "max_err_max": 0.06},
            {"map": "diem", "trials": 50, "false_lost": 2, "contact": 1, "min_health_median": 0.7,
             "max_err_max": 0.1}]
    table, checks = brt.readme_table("person", rows)
    assert "| false 'lost' (within 0.15 m and 3 deg of the truth) | 0 | 2 |" in table
    assert "| trials with contact | 0 | 1 |" in table
    assert checks == [("default: 0 false lost", True), ("diem: 0 false lost", False)]
    readme = tmp_path / "README.md"
    readme.write_text("before\n<!-- relocalization-person:begin -->\nold\n<!-- relocalization-person:end -->\nafter\n")
    monkeypatch.setattr(brt, "ARGS", brt.argparse.Namespace(trials=50, maps="default,diem", jobs=2, seed=1))
    brt.write_readme(str(readme), "person", rows)
    text = readme.read_text()
    assert "old" not in text and text.startswith("before\n") and text.endswith("after\n")
    assert "machine: " in text and "--kind person --trials 50" in text
    assert "targets: default: 0 false lost: met; diem: 0 false lost: NOT met" in text
    with pytest.raises(ValueError, match="relocalization-tree"):
        brt.write_readme(str(readme), "mixed", [kidnap_result("default", 1.0)])
