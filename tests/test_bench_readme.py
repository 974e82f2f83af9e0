"""benchmarks/_readme.run_with_readme: a benchmark's printed output goes into its README section."""
from __future__ import annotations

import sys

from tests.conftest import ROOT

sys.path.insert(0, str(ROOT))
from benchmarks._readme import commit_line, run_with_readme  # noqa: E402

README = "# title\n\ntext\n<!-- speed-x:begin -->\nold numbers\n<!-- speed-x:end -->\nafter\n"


def _bench(lines, rc=0):
    seen = {}

    def main(argv):
        seen["argv"] = list(argv)
        assert sys.stdout.encoding, "the tee has the stream's attributes (py_trees reads encoding)"
        for line in lines:
            print(line)
        return rc
    return main, seen


def test_output_and_commit_replace_the_section_and_the_rest_stays(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text(README)
    main, seen = _bench(["machine: test box", "RATIO 1.23"])
    assert run_with_readme(main, "speed-x", ["--runs", "2", "--readme", str(readme)]) == 0
    assert seen["argv"] == ["--runs", "2"], "the script's own arguments reach it, --readme does not"
    text = readme.read_text()
    assert "old numbers" not in text and "machine: test box\nRATIO 1.23\n```" in text
    assert text.startswith("# title\n\ntext\n<!-- speed-x:begin -->\n```\ncommit: ")
    assert text.endswith("<!-- speed-x:end -->\nafter\n")
    assert "RATIO 1.23" in capsys.readouterr().out, "the output is still printed"


def test_a_missing_section_is_one_error_before_the_benchmark_runs(tmp_path, capsys):
    readme = tmp_path / "README.md"
    readme.write_text("no markers here\n")
    main, seen = _bench(["x"])
    assert run_with_readme(main, "speed-x", ["--readme", str(readme)]) == 2
    assert "argv" not in seen
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "speed-x:begin" in err[0] and str(readme) in err[0]
    assert readme.read_text() == "no markers here\n"


def test_a_failed_benchmark_leaves_the_readme_alone(tmp_path):
    readme = tmp_path / "README.md"
    readme.write_text(README)
    main, _ = _bench(["half"], rc=1)
    assert run_with_readme(main, "speed-x", ["--readme", str(readme)]) == 1
    assert readme.read_text() == README


def test_without_readme_nothing_is_written(tmp_path):
    main, seen = _bench(["x"])
    assert run_with_readme(main, "speed-x", ["--seed", "3"]) == 0
    assert seen["argv"] == ["--seed", "3"]


def test_commit_line_outside_a_checkout(tmp_path):
    assert commit_line(tmp_path) == "commit: unknown"


def test_commit_line_says_modified_for_code_but_not_for_the_readme_being_written(tmp_path):
    import subprocess
    git = ["git", "-c", "user.name=t", "-c", "user.email=t@t", "-c", "commit.gpgsign=false"]
    subprocess.run(["git", "init", "-q", str(tmp_path)], check=True)
    (tmp_path / "README.md").write_text("r\n")
    (tmp_path / "code.py").write_text("x = 1\n")
    subprocess.run(git + ["add", "."], cwd=tmp_path, check=True)
    subprocess.run(git + ["commit", "-qm", "c"], cwd=tmp_path, check=True)
    clean = commit_line(tmp_path, ("README.md",))
    assert clean.startswith("commit: ") and "modified" not in clean
    (tmp_path / "README.md").write_text("numbers\n")
    assert commit_line(tmp_path, ("README.md",)) == clean
    assert commit_line(tmp_path).endswith(", working tree modified")
    (tmp_path / "code.py").write_text("x = 2\n")
    assert commit_line(tmp_path, ("README.md",)).endswith(", working tree modified")


def test_every_timed_part_of_the_breakdown_still_exists():
    """benchmarks/bench_breakdown.py wraps methods by name: a rename must fail here, not in a benchmark run."""
    from benchmarks.bench_breakdown import PARTS, _find
    labels = {"loop"} | {p[0] for p in PARTS}
    for label, parent, module, cls, method in PARTS:
        owner, name = _find(module, cls, method)
        assert callable(getattr(owner, name)), label
        assert parent in labels, f"{label}: unknown parent {parent}"
