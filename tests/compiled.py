"""The project's optional compiled modules (setup.py) as the tests find them.

``pip install .`` builds them into site-packages, while tests run from the repository import the
source tree, which holds them only after ``pip install -e .``; :func:`installed_extension` finds
a module either way. Under CI (``CI`` set) the install must have built it."""
from __future__ import annotations

import importlib.util
import os
import sys
from importlib.machinery import EXTENSION_SUFFIXES
from pathlib import Path
from types import ModuleType
from typing import Optional

import numpy as np
import pytest


def installed_extension(package: str, name: str, imported: Optional[ModuleType]) -> Optional[ModuleType]:
    """``package.name`` (``imported`` when the source tree has it, else the one the install put on
    ``sys.path``); None where it was not built, an AssertionError under CI."""
    if imported is not None:
        return imported
    for entry in sys.path:
        for suffix in EXTENSION_SUFFIXES:
            path = Path(entry or ".").joinpath(*package.split(".")) / (name + suffix)
            if path.is_file():
                spec = importlib.util.spec_from_file_location(f"{package}.{name}", path)
                module = importlib.util.module_from_spec(spec)
                spec.loader.exec_module(module)
                return module
    if os.environ.get("CI"):
        raise AssertionError(f"CI: the install did not build {package}.{name} "
                             "(needs a C compiler and Python's headers)")
    return None


def needs(module: Optional[ModuleType], what: str):
    """A skip mark for tests of the compiled ``what`` where it was not built."""
    return pytest.mark.skipif(module is None, reason=f"{what} was not built by the install "
                              "(no C compiler or Python headers); the numpy version runs instead")


def thin_walls_grid():
    """An OccupancyGrid of 8 x 6 m at 0.05 m (origin (-2, -1)) to cast rays through: one-cell walls,
    two diagonals of corner-touching cells, a pillar, open edges."""
    from planning.maps import OccupancyGrid
    occ = np.zeros((120, 160), dtype=bool)
    occ[10, 10:150] = True
    occ[10:110, 80] = True
    for k in range(60):
        occ[30 + k, 20 + k] = True
        occ[30 + k, 140 - k] = True
    occ[95:100, 30:34] = True
    return OccupancyGrid.from_occupied(occ, 0.05, (-2.0, -1.0))


def compiled_fixture(owner: ModuleType, attribute: str, module: Optional[ModuleType]):
    """A pytest fixture that puts the built ``module`` in ``owner.attribute`` (where the source
    tree's import found none) for the test, and returns it."""
    @pytest.fixture
    def compiled(monkeypatch):
        monkeypatch.setattr(owner, attribute, module)
        return module
    return compiled
