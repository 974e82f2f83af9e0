"""Perception's bad-input error: an image, depth or model file that cannot be used.

Subclasses of :class:`planning.errors.InputError` (``message``, then the ``file``, ``line``
and ``field`` keywords; ``one_line()`` names the file and the field); the CLI prints it and
exits 2. Running pipelines never raise it on a bad frame: the manager counts and logs bad
frames instead.
"""
from __future__ import annotations

from planning.errors import InputError


class PerceptionInputError(InputError):
    """Bad perception input: ``file: field 'x': message``."""


class ImageError(PerceptionInputError):
    """An RGB or depth image that cannot be read or has the wrong shape or encoding."""
