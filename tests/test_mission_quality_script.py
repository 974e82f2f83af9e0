"""benchmarks/mission_quality.py: the targets it checks and the README sections it rewrites."""
from __future__ import annotations

import pytest

from benchmarks.mission_quality import BATCHES, replace_section, section_body, targets


def aggregate(rate, viol=0, coll=0, ratio=1.2):
    return {"success_rate": rate, "runs_with_violations": viol, "runs_with_collisions": coll,
            "median_time_ratio": ratio}


def test_targets_need_rate_zeros_and_ratio():
    b = BATCHES["default-1"]
    assert all(ok for _, ok in targets(b, aggregate(0.975)))
    assert [ok for _, ok in targets(b, aggregate(0.965))] == [False, True, True, True]
    assert [ok for _, ok in targets(b, aggregate(0.99, viol=1, coll=2, ratio=1.4))] == [True, False, False, False]
    assert not targets(b, aggregate(0.99, ratio=None))[-1][1], "no kidnap-free success: ratio unmet"
    assert len(targets(BATCHES["diem-1"], aggregate(0.95))) == 3  # no ratio target on DIEM


def test_a_section_is_replaced_between_its_markers_only():
    text = "intro\n<!-- bench-x:begin -->\nold\n<!-- bench-x:end -->\nafter\n"
    body = section_body("CPU", "table line", [("success >= 97 %", False)])
    out = replace_section(text, "bench-x", body)
    assert out.startswith("intro\n<!-- bench-x:begin -->\n```\nmachine: CPU\ntable line\n")
    assert "targets: success >= 97 %: NOT met" in out and "old" not in out
    assert out.endswith("<!-- bench-x:end -->\nafter\n")
    assert replace_section(out, "bench-x", body) == out  # idempotent
    with pytest.raises(ValueError, match="bench-y:begin"):
        replace_section(text, "bench-y", body)
