"""argparse types for the command line's options, and checks of output paths: a bad value is
one line and exit 2.

Each type raises ``argparse.ArgumentTypeError`` with the reason; the parser
(mission.cli.OneLineParser) prints ``cone-mission CMD: error: argument --x: reason``.
"""
from __future__ import annotations

import argparse
import math


def _number(text: str, kind: type) -> float:
    try:
        value = kind(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected {'an integer' if kind is int else 'a number'}, got {text!r}") from None
    if kind is float and not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"expected a finite number, got {text!r}")
    return value


def non_negative_int(text: str) -> int:
    """An integer >= 0 (seeds)."""
    value = int(_number(text, int))
    if value < 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {value}")
    return value


def positive_int(text: str) -> int:
    """An integer >= 1 (counts)."""
    value = int(_number(text, int))
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def domain_id(text: str) -> int:
    """A ROS_DOMAIN_ID in 0-101 or 215-232 (the ranges mission.ros.env accepts on Linux)."""
    value = int(_number(text, int))
    if not (0 <= value <= 101 or 215 <= value <= 232):
        raise argparse.ArgumentTypeError(f"must be in 0-101 or 215-232, got {value}")
    return value


def positive_float(text: str) -> float:
    """A finite number > 0 (factors, durations)."""
    value = _number(text, float)
    if value <= 0.0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text}")
    return value


def non_negative_float(text: str) -> float:
    """A finite number >= 0 (times)."""
    value = _number(text, float)
    if value < 0.0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text}")
    return value


def finite_float(text: str) -> float:
    """Any finite number."""
    return _number(text, float)


def rate(text: str) -> float:
    """A fraction in [0, 1]."""
    value = _number(text, float)
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in 0..1, got {text}")
    return value


def writable_folder(path, option: str):
    """Create folder ``path`` (and its parents) if needed and check that files can be written
    in it; an InputError naming the option otherwise (exists as a file, read-only, ...)."""
    import os
    import tempfile
    from pathlib import Path

    from planning.errors import InputError

    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError("exists and is not a folder", file=str(path), field=option)
    try:
        path.mkdir(parents=True, exist_ok=True)
        fd, probe = tempfile.mkstemp(prefix=".write-test-", dir=path)
        os.close(fd)
        os.unlink(probe)
    except OSError as err:
        raise InputError(f"cannot write here ({err.strerror or err})", file=str(path), field=option) from None
    return path

