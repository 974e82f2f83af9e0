"""What the camera pair costs on the network when the mission runs off the robot: raw
sensor_msgs/Image payload rates for the shipped OAK-D settings (ros/params/oakd.yaml) and a
lighter one. ``python -m mission.ros.bandwidth`` prints the table the README quotes. No ROS import.
"""
from __future__ import annotations

from typing import Iterable, Tuple

#: (stream, width px, height px, bytes per pixel, frames per second)
SHIPPED = (("RGB preview bgr8", 400, 400, 3, 10.0), ("depth 16UC1 aligned", 1280, 720, 2, 10.0))
#: depth at 640 x 360 (stereo.i_width / i_height halved): a quarter of the bytes
LIGHTER = (("RGB preview bgr8", 400, 400, 3, 10.0), ("depth 16UC1 640x360", 640, 360, 2, 10.0))


def rate_mb_s(width: int, height: int, bytes_per_px: int, fps: float) -> float:
    """Raw image payload in MB/s (10^6 bytes per second), headers left out."""
    return width * height * bytes_per_px * fps / 1e6


def table(streams: Iterable[Tuple[str, int, int, int, float]]) -> str:
    rows, total = [], 0.0
    for name, w, h, b, fps in streams:
        r = rate_mb_s(w, h, b, fps)
        total += r
        rows.append(f"| {name} | {w} x {h} | {fps:g} fps | {r:.1f} MB/s |")
    rows.append(f"| total | | | {total:.1f} MB/s |")
    return "\n".join(rows)


HEADER = "| stream | size | rate | raw payload |\n|---|---|---|---|"


def main() -> int:
    print(HEADER)
    print(table(SHIPPED))
    print(f"\nlighter (depth at 640 x 360):\n\n{HEADER}")
    print(table(LIGHTER))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
