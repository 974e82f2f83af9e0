"""Perception's bad-input error: an image or depth file that cannot be used.

A ``ValueError`` subclass with a one-line message naming the file and the field, and
``one_line()`` returning it; the CLI prints it and exits 2. Running pipelines never raise
it on a bad frame: the manager counts and logs bad frames instead.
"""
from __future__ import annotations

from typing import Optional


class PerceptionInputError(ValueError):
    """Bad perception input: ``file: field 'x': message``."""

    def __init__(self, message: str, file: Optional[str] = None, field: Optional[str] = None):
        self.file, self.field, self.message = file, field, message
        where = f"{file}: " if file else ""
        what = f"field '{field}': " if field else ""
        super().__init__(f"{where}{what}{message}")

    def one_line(self) -> str:
        text = str(self)
        return text.splitlines()[0] if text else self.message


class ImageError(PerceptionInputError):
    """An RGB or depth image that cannot be read or has the wrong shape or encoding."""
