"""What the benchmark scripts share: the machine's load, and writing a result file.

The scripts run as ``python benchmarks/<name>.py``, so this folder is on
``sys.path`` and ``from _common import ...`` finds this module.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any


def load_average() -> float | None:
    """The 1-minute load average (None where /proc/loadavg is unreadable): a busy-machine guard."""
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return None


def write_result(path: str | Path, data: Any) -> Path:
    """Write ``data`` as indented JSON to ``path`` (folders made as needed) and say where."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(data, indent=1))
    print(f"wrote {path}")
    return path
