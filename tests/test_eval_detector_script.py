"""benchmarks/eval_detector.py: the learned detector's targets it checks."""
from __future__ import annotations

from benchmarks.eval_detector import target_checks


class Score:
    def __init__(self, ap50, colour=1.0, flips=0):
        self._s = {"ap50": ap50, "colour_accuracy": colour, "side_flips": flips}

    def summary(self):
        return self._s


def results(ven=(0.85, 0.99, 0), fsc=0.80, rendered=(0.96, 0.99), colour_fsc=0.65):
    return {"color": {"ven": (Score(0.6), []), "fsc": (Score(colour_fsc), []), "rendered": (Score(0.7), [])},
            "learned": {"ven": (Score(*ven), []), "fsc": (Score(fsc), []), "rendered": (Score(*rendered), [])}}


def test_all_targets_met():
    checks = target_checks(results(), {"learned": (12.0, 12.5, 15.0, 20.0)})
    assert len(checks) == 4 and all(ok for _, ok in checks)


def test_each_target_can_fail():
    assert [ok for _, ok in target_checks(results(ven=(0.79, 0.99, 0)), {})] == [False, True, True]
    assert not target_checks(results(ven=(0.9, 0.99, 1)), {})[0][1], "one side-flipping swap fails ven"
    assert not target_checks(results(fsc=0.74, colour_fsc=0.65), {})[1][1], "fsc needs color + 0.10"
    assert target_checks(results(fsc=0.75, colour_fsc=0.65), {})[1][1]
    assert not target_checks(results(rendered=(0.96, 0.97)), {})[2][1], "rendered colour >= 0.98"
    assert not target_checks(results(), {"learned": (30.5, 30.0, 31.0, 20.0)})[3][1], "median ms > 30"


def test_no_checks_without_both_detectors():
    assert target_checks({"learned": results()["learned"]}, {}) == []
