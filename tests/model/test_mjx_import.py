"""Importing MJX through tnmjx keeps Warp's absence notices out of standard output."""

from __future__ import annotations

import subprocess
import sys

from tnmjx.model.mjx_import import WARP_NOTICES, import_mjx


def _stdout(code: str) -> str:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=300).stdout


def test_import_mjx_prints_no_warp_notice_and_returns_mjx():
    raw = _stdout("from mujoco import mjx")
    quiet = _stdout("from tnmjx.model.mjx_import import import_mjx; m = import_mjx(); print('ok', m.__name__)")
    assert quiet.splitlines() == ["ok mujoco.mjx"]
    # where Warp is installed mujoco.mjx prints nothing to filter; where it is not, the raw import shows it
    try:
        import warp  # noqa: F401
    except ImportError:
        assert any(line.startswith(WARP_NOTICES) for line in raw.splitlines()), raw
    mjx = import_mjx()
    assert mjx is sys.modules["mujoco.mjx"] and callable(mjx.put_model)
