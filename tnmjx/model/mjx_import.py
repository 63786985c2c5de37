"""``mujoco.mjx``, imported without the lines it prints when its optional Warp backend is absent.

On import, ``mujoco.mjx`` tries the NVIDIA Warp backend and, where Warp is
not installed (every CPU machine of this project), prints ``Failed to import
warp: ...`` and ``Failed to import mujoco_warp: ...`` to standard output.
tnmjx does not use that backend, so the two lines read as an error in the
output of every command that touches MJX.  :func:`import_mjx` imports the
module with standard output captured, logs those two lines at debug level
and passes anything else through unchanged.
"""

from __future__ import annotations

import contextlib
import io
import logging
import sys

_LOG = logging.getLogger(__name__)
#: the prefixes of the lines mujoco.mjx prints when Warp is missing
WARP_NOTICES = ("Failed to import warp:", "Failed to import mujoco_warp:")


def import_mjx():
    """The ``mujoco.mjx`` module (imported once; later calls return it)."""
    mod = sys.modules.get("mujoco.mjx")
    if mod is not None:
        return mod
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        from mujoco import mjx
    for line in buf.getvalue().splitlines():
        if line.startswith(WARP_NOTICES):
            _LOG.debug("mujoco.mjx: %s", line)
        else:
            print(line)
    return mjx
