"""The localization package's input error (a ``ValueError`` with a one-line message).

Raised for bad input handed to the library: a scan whose arrays do not fit its angles, a
map without free cells, a non-finite pose or a parameter out of range. The message names
the source (file or object) and the field, like ``planning.errors.InputError``.
"""
from __future__ import annotations

from typing import Optional


class LocalizationError(ValueError):
    """Bad input to localization/. ``one_line()`` returns ``source: field 'f': message``."""

    def __init__(self, message: str, source: Optional[str] = None, field: Optional[str] = None):
        self.source, self.field, self.message = source, field, message
        where = f"{source}: " if source else ""
        what = f"field '{field}': " if field else ""
        super().__init__(f"{where}{what}{message}")

    def one_line(self) -> str:
        text = str(self)
        return text.splitlines()[0] if text else self.message
