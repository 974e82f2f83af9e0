"""What every benchmark prints about the machine it ran on."""
from __future__ import annotations

import platform
from pathlib import Path


def cpu_name() -> str:
    """The CPU's model name from /proc/cpuinfo, else what platform knows."""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine_line() -> str:
    """CPU, logical CPUs, Python, numpy, OS and the 1-minute load average (a shared machine
    inflates wall times; compare CPU times there)."""
    import os

    try:
        import numpy as np
        numpy_version = np.__version__
    except ImportError:
        numpy_version = "-"
    try:
        load = "%.1f" % os.getloadavg()[0]
    except OSError:
        load = "?"
    return (f"{cpu_name()}, {os.cpu_count()} logical CPUs, Python {platform.python_version()}, "
            f"numpy {numpy_version}, {platform.system()} {platform.release()}, load average {load}")
