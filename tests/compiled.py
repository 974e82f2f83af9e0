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

import pytest


def installed_extension(package: str, name: str, imported: Optional[ModuleType]) -> Optional[ModuleType]:
    """``package.name`` (``imported`` when the source tree has it, else the one the install put on
    ``sys.path``); None where it was not built, an AssertionError under CI."""
    if imported is not None:
        return imported
    for entry in sys.path:
        for suffix in EXTENSION_SUFFIXES:
            path = Path(entry or ".") / package / (name + suffix)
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
