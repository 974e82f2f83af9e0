"""The README's copies of generated output stay current."""
from __future__ import annotations

import subprocess
import sys

from tests.conftest import ROOT


def block(text: str, name: str) -> str:
    inner = text.split(f"<!-- {name}:begin -->")[1].split(f"<!-- {name}:end -->")[0]
    return inner.strip().strip("`").strip()


def test_readme_tree_matches_the_cli():
    readme = (ROOT / "README.md").read_text()
    done = subprocess.run([sys.executable, "-m", "mission.cli", "tree", "--format", "unicode"], cwd=ROOT,
                          capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    assert block(readme, "tree") == done.stdout.strip()


def test_readme_scenario_mix_is_the_generators():
    from mission.bench.generator import mix_table

    assert block((ROOT / "README.md").read_text(), "mix") == mix_table().strip()
