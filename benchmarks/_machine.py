"""What every benchmark prints about the machine it ran on."""
from __future__ import annotations

import platform
from pathlib import Path


def cpu_name(cpuinfo: str | None = None) -> str:
    """The CPU's model name from /proc/cpuinfo (or the text ``cpuinfo``), with its x86 family,
    model and stepping when listed: a virtual machine's bare name ("AMD EPYC") covers CPU
    generations of very different speed, so numbers from two machines of the same name are
    comparable only when these match. Else what platform knows."""
    fields: dict[str, str] = {}
    try:
        text = Path("/proc/cpuinfo").read_text() if cpuinfo is None else cpuinfo
    except OSError:
        text = ""
    for line in text.splitlines():
        if not line.strip():
            break  # the first processor's block is enough
        key, _, value = line.partition(":")
        fields.setdefault(key.strip().lower(), value.strip())
    name = fields.get("model name")
    if not name:
        return platform.processor() or platform.machine() or "unknown CPU"
    ids = [(label, fields.get(key)) for label, key in
           (("family", "cpu family"), ("model", "model"), ("stepping", "stepping"))]
    ids = [f"{label} {value}" for label, value in ids if value]
    return f"{name} ({', '.join(ids)})" if ids else name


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
