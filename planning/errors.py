"""The project's one error type for bad input (config, scenario, map, image, message).

Its message is one line that names the file, the line where known, and the field:
``mission.yaml:12: field 'goal': expected [x, y, yaw_deg]``. The CLI prints it and exits 2.
Leaf packages (planning/, perception/, localization/) raise their own ``ValueError``
subclasses with the same one-line form; the CLI treats every ``ValueError`` subclass that
defines ``one_line`` alike.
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
        self.file, self.line, self.field, self.message = file, line, field, message
        super().__init__(format_location(file, line, field, message))

    def one_line(self) -> str:
        return str(self).splitlines()[0] if str(self) else self.message
