"""The project's one error type for bad input (config, scenario, map, image, message).

Its message is one line that names the file, the line where known, and the field:
``mission.yaml:12: field 'goal': expected [x, y, yaw_deg]``. The CLI prints it and exits 2.
Every package's bad-input error is a subclass with the same arguments (``message`` first,
then the ``file``, ``line`` and ``field`` keywords): ``MapError`` (planning/maps.py),
``PerceptionInputError``/``ImageError`` (perception/errors.py), ``LocalizationError``
(localization/errors.py), ``ScenarioError`` (mission/scenario.py). The CLI catches them all
as ``InputError`` (any ``ValueError`` with ``one_line``).
"""
from __future__ import annotations

from typing import Optional


def format_location(file: Optional[str], line: Optional[int], field: Optional[str], message: str) -> str:
    """``file:line: field 'x': message`` with the parts that are known."""
    where = ""
    if file:
        where = str(file)
        if line:
            where += f":{line}"
        where += ": "
    what = f"field '{field}': " if field else ""
    return f"{where}{what}{message}"


class InputError(ValueError):
    """Bad user input. ``str(err)`` is one line naming file, line and field."""

    def __init__(self, message: str, file: Optional[str] = None, line: Optional[int] = None,
                 field: Optional[str] = None):
        self.file = None if file is None else str(file)
        self.line, self.field, self.message = line, field, message
        super().__init__(self.describe())

    def describe(self) -> str:
        """The full message; subclasses with another house style override this only."""
        return format_location(self.file, self.line, self.field, self.message)

    def one_line(self) -> str:
        text = str(self)
        return text.splitlines()[0] if text else self.message
