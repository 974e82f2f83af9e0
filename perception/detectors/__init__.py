"""Cone detectors behind one interface, and ``make_detector(spec)``.

Specs: ``"learned"`` (the default: the project's own trained model, shipped in
perception/models/, through OpenCV DNN; ``"learned:PATH.onnx"`` for another file of that
format; it beats ``color`` on both real validation sources, README "The learned detector"),
``"learned-flip[:PATH.onnx]"`` (the same model, also run on the mirrored image and the outputs
averaged: twice the time, more cones found in the robot's view),
``"color"`` (HSV + shape tests, no model file), ``"onnx:PATH"`` (a YOLOv8 ONNX model through
OpenCV DNN). Further backends (a torch one) register a
constructor with ``register_backend(name, factory)``; ``factory(arg) -> Detector`` gets the
text after the colon (or None).
"""
from __future__ import annotations

from typing import Callable, Dict, Optional

from perception.detectors.base import Detector
from perception.detectors.color import ColorDetector, ColorDetectorParams
from perception.errors import PerceptionInputError

DEFAULT_DETECTOR = "learned"

_BACKENDS: Dict[str, Callable[[Optional[str]], Detector]] = {}


def register_backend(name: str, factory: Callable[[Optional[str]], Detector]) -> None:
    """Make ``make_detector("name[:arg]")`` call ``factory(arg)``."""
    _BACKENDS[name] = factory


def _color(arg: Optional[str]) -> Detector:
    if arg:
        raise PerceptionInputError(f"the color detector takes no argument, got {arg!r}", field="detector")
    return ColorDetector()


def _onnx(arg: Optional[str]) -> Detector:
    if not arg:
        raise PerceptionInputError("expected onnx:MODEL.onnx", field="detector")
    from perception.detectors.yolo_onnx import OnnxDetector
    return OnnxDetector(arg)


def _learned(arg: Optional[str]) -> Detector:
    from perception.detectors.learned import LearnedDetector
    return LearnedDetector(arg or None)


def _learned_flip(arg: Optional[str]) -> Detector:
    from perception.detectors.learned import LearnedDetector
    return LearnedDetector(arg or None, flip=True)


register_backend("color", _color)
register_backend("learned", _learned)
register_backend("learned-flip", _learned_flip)
register_backend("colour", _color)
register_backend("onnx", _onnx)


def make_detector(spec: str = DEFAULT_DETECTOR) -> Detector:
    """A detector from ``"color"`` or ``"onnx:PATH"``; bad specs raise PerceptionInputError."""
    name, _, arg = (spec or "").partition(":")
    factory = _BACKENDS.get(name.strip().lower())
    if factory is None:
        known = ", ".join(sorted(set(_BACKENDS) - {"colour"}))
        raise PerceptionInputError(f"unknown detector {spec!r} (known: {known}; e.g. color, onnx:MODEL.onnx)",
                                   field="detector")
    return factory(arg or None)


__all__ = ["Detector", "ColorDetector", "ColorDetectorParams", "make_detector", "register_backend",
           "DEFAULT_DETECTOR"]
