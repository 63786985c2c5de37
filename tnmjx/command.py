"""How a tnmjx command runs: its logging, and how it ends when it is stopped.

Logging: a command's root logger gets one handler on standard error at
WARNING (:func:`configure_logging`), unless the process configured logging
itself.  Without it, the first module-level ``logging.debug`` call of a
library (``mujoco.mjx`` makes one when it picks a device) runs
``logging.basicConfig()``, whose handler has no level, and every INFO record
that propagates to the root, such as the Dask scheduler's start-up lines,
is printed.

Stopping: a study runs for hours, often in the background (``nohup``, a
batch scheduler), where Ctrl-C cannot reach it: a shell starts background
jobs with SIGINT ignored, and schedulers such as SLURM stop a job with
SIGTERM.  While :func:`run_command` runs a command, SIGTERM raises
:class:`Terminated` (a ``KeyboardInterrupt``), so both unwind the same way:
``with`` blocks close the evaluation store and the Dask cluster, every
finished batch is already committed and every finished optimizer iteration
checkpointed, and the command ends with one line and the conventional exit
status (130 for SIGINT, 143 for SIGTERM) instead of a traceback.
"""

from __future__ import annotations

import contextlib
import logging
import signal
import sys
import threading
from collections.abc import Callable, Iterator

from tnmjx.errors import TnmjxError

#: exit statuses of a command stopped by SIGINT and by SIGTERM (128 + the signal number)
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived; unwinds like Ctrl-C."""


@contextlib.contextmanager
def sigterm_as_interrupt() -> Iterator[None]:
    """Within the block, SIGTERM raises :class:`Terminated` (main thread only; elsewhere nothing changes)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _raise(signum, frame):
        raise Terminated(signum)

    previous = signal.signal(signal.SIGTERM, _raise)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


def configure_logging(level: int = logging.WARNING) -> None:
    """Give the root logger a standard-error handler at ``level``, unless it has handlers already."""
    root = logging.getLogger()
    if root.handlers:
        return
    handler = logging.StreamHandler()
    handler.setLevel(level)
    handler.setFormatter(logging.Formatter("%(levelname)s %(name)s: %(message)s"))
    root.addHandler(handler)


def run_command(prog: str, func: Callable[[], int]) -> int:
    """Run ``func`` and map how it ends to an exit status: its own, 2 for a tnmjx error, 130/143 when stopped."""
    configure_logging()
    try:
        with sigterm_as_interrupt():
            return func()
    except TnmjxError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        how = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"\n{prog}: {how}; what finished is kept: run the same command again to resume", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED
