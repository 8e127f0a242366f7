"""What machine a figure was measured on: processor, cores, system and the numerical libraries."""

from __future__ import annotations

import os
import platform
from pathlib import Path

import numba
import numpy as np


def machine_description() -> str:
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return (f"{model}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
            f"Python {platform.python_version()}, numba {numba.__version__}, numpy {np.__version__}")
