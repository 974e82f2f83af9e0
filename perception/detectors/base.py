"""The detector interface every backend implements (color, onnx, later torch).

A detector maps one BGR uint8 image (H, W, 3) to a list of ``Detection`` boxes in that
image's pixels. It holds no clock and no frame-to-frame state, so the manager may call it
from any loop. Backends that cannot tell a colour return ``colour="unknown"`` and the
pipeline's colour classifier fills it in.
"""
from __future__ import annotations

from typing import List, Protocol, runtime_checkable

import numpy as np

from perception.detection import Detection


@runtime_checkable
class Detector(Protocol):
    """``detect(bgr) -> list[Detection]``; ``name`` says which backend it is."""

    name: str

    def detect(self, bgr: np.ndarray) -> List[Detection]:
        ...
