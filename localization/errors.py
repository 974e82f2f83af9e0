"""The localization package's input error, a :class:`planning.errors.InputError`.

Raised for bad input handed to the library: a scan whose arrays do not fit its angles, a
map without free cells, a non-finite pose or a parameter out of range. ``file`` names the
source (a file, or the object such as ``"mcl"`` or ``"scan"``), ``field`` the parameter:
``one_line()`` is ``source: field 'f': message``.
"""
from __future__ import annotations

from planning.errors import InputError


class LocalizationError(InputError):
    """Bad input to localization/ (``message``, ``file=`` source, ``field=``)."""
