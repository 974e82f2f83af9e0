"""Test-suite wide setup: the repository root on sys.path and where shared/ data lives."""
from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / "shared"
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))


@pytest.fixture
def shared_dir() -> Path:
    """../shared beside the checkout (CI has it, a fresh clone does not: then skip)."""
    if not SHARED.is_dir():
        pytest.skip(f"shared data not found at {SHARED} (only present beside the project's CI checkout)")
    return SHARED
