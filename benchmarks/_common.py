"""What the benchmark scripts share: the machine's load, the host it ran on, and writing a result file.

The scripts run as ``python benchmarks/<name>.py``, so this folder is on
``sys.path`` and ``from _common import ...`` finds this module.
"""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path
from typing import Any

from tnmjx.fileio import write_atomic


def load_average() -> float | None:
    """The 1-minute load average (None where /proc/loadavg is unreadable): a busy-machine guard."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def host() -> dict[str, Any]:
    """The host a figure was measured on: CPU model, logical CPUs and whether it has AVX-512 (numpy's
    vectorised math picks its kernels by it, and per-core speed differs between host kinds)."""
    model, flags = platform.processor() or None, set()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model in (None, "", platform.machine()):
                model = value.strip()
            elif key.strip() == "flags" and not flags:
                flags = set(value.split())
    except OSError:
        pass
    return {"cpu": model, "logical_cpus": os.cpu_count(), "avx512f": "avx512f" in flags if flags else None}


def write_result(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` (folders made as needed) and say where; a dict gains
    the :func:`host` it was measured on under ``"host"`` unless it names one."""
    path = Path(path)
    if isinstance(data, dict) and "host" not in data:
        data = {**data, "host": host()}
    write_atomic(path, json.dumps(data, indent=1))
    print(f"wrote {path}")
    return path
