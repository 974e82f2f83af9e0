"""benchmarks/tune_decoder.py: decoding variants scored on the synthetic tuning frames."""
from __future__ import annotations

import pytest

from benchmarks._readme import run_with_readme
from benchmarks.tune_decoder import TUNING_SETS, main
from mission.detector_training.train import HELDOUT_SEED0


def test_tuning_frames_are_neither_training_nor_held_out():
    """Training seeds lie below HELDOUT_SEED0; the held-out table uses the 1000 from it."""
    for seed0 in TUNING_SETS.values():
        assert seed0 >= HELDOUT_SEED0 + 1000


def test_prints_both_decodings_and_writes_the_readme_section(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("a\n<!-- decoder-tuning:begin -->\nold\n<!-- decoder-tuning:end -->\nb\n")
    assert run_with_readme(main, "decoder-tuning", ["--frames", "2", "--iou", "0.4", "--iou-other", "0.5",
                                                    "--readme", str(readme)]) == 0
    rows = [line.split() for line in capsys.readouterr().out.splitlines() if line.startswith(("peaks", "dense"))]
    assert [r[:2] for r in rows[:3]] == [["peaks", "0.40"], ["dense", "0.40"], ["dense", "0.40/0.50"]]
    assert rows[3][:3] == ["dense,", "flip", "0.40/0.50"]
    assert all(0.0 <= float(v) <= 1.0 for r in rows for v in r[-8:])
    text = readme.read_text()
    assert "old" not in text and "dense             0.40" in text and "commit: " in text and text.endswith("b\n")


@pytest.mark.parametrize("args", [["--frames", "0"], ["--iou", "1.5"], ["--iou-other", "0"],
                                  ["--model", "no-such-model.onnx"]])
def test_bad_arguments_exit_2(args, capsys):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and len(err.strip().splitlines()) == 1
