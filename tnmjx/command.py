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

Two ways a stop could still go wrong are closed here:

- The raise can be lost.  A signal's handler runs wherever the main thread
  executes Python next, and Python ignores an exception raised in a garbage
  collector callback or a ``__del__`` (it prints "Exception ignored in").
  JAX registers such a callback (``_xla_gc_callback``), and a SIGTERM that
  lands in it used to be dropped: the command ran to its end and exited
  with 0.  So the handlers of SIGTERM and SIGINT also keep the signal, and
  the mission loop (once a control period) and the evaluator (once a batch
  is stored) call :func:`check_stop`, which raises a lost stop again.  The
  lost raise's "Exception ignored" traceback is not printed.
- The exit can crash.  JAX lets a stop interrupt a wait on an XLA
  compilation (the MPC step compiles at the first control period of each
  batch size), but the compilation goes on in XLA's thread pool, and when
  the interpreter then finalizes, that thread crashes the process
  (SIGSEGV in ``xla::ifrt::SingleDeviceSharding::Create``, or SIGABRT):
  exit status 139 or 134 instead of 143.  :func:`exit_process`, which the
  ``tnmjx`` program and the study modules end with, leaves a stopped
  command with ``os._exit`` once its output is flushed.  By then every
  ``with`` block has unwound (store and cluster closed); only the
  interpreter's finalization is skipped.
"""

from __future__ import annotations

import contextlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Callable, Iterator
from typing import NoReturn

from tnmjx.errors import TnmjxError

#: exit statuses of a command stopped by SIGINT and by SIGTERM (128 + the signal number)
EXIT_INTERRUPTED = 128 + signal.SIGINT
EXIT_TERMINATED = 128 + signal.SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM arrived; unwinds like Ctrl-C."""


#: the signal that arrived within :func:`stops_as_interrupts`, until the block ends
_pending: list[int] = []


def check_stop() -> None:
    """Raise the stop again if SIGTERM or SIGINT arrived and its first raise was lost (see the module doc)."""
    if _pending:
        if _pending[0] == signal.SIGTERM:
            raise Terminated(_pending[0])
        raise KeyboardInterrupt


@contextlib.contextmanager
def stops_as_interrupts() -> Iterator[None]:
    """Within the block SIGTERM raises :class:`Terminated`, and both it and SIGINT are kept for :func:`check_stop`.

    SIGINT is handled only where Python's own handler is installed (a background job ignores it, and
    that stays so).  Main thread only; elsewhere nothing changes.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def _terminate(signum, frame):
        _pending[:] = [signum]
        raise Terminated(signum)

    def _interrupt(signum, frame):
        _pending[:] = [signum]
        raise KeyboardInterrupt

    previous_hook = sys.unraisablehook

    def _quiet_lost_stop(unraisable):
        # a lost stop is kept for check_stop: its "Exception ignored in" traceback would only be noise
        if not (_pending and isinstance(unraisable.exc_value, KeyboardInterrupt)):
            previous_hook(unraisable)

    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _terminate)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _interrupt)
    sys.unraisablehook = _quiet_lost_stop
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        sys.unraisablehook = previous_hook
        _pending.clear()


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
        with stops_as_interrupts():
            return func()
    except TnmjxError as exc:
        print(f"{prog}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        how = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"\n{prog}: {how}; what finished is kept: run the same command again to resume", file=sys.stderr)
        return EXIT_TERMINATED if isinstance(exc, Terminated) else EXIT_INTERRUPTED


def exit_process(code: int) -> NoReturn:
    """End the program with ``code``; a stopped command (130, 143) skips finalization (see the module doc)."""
    if code in (EXIT_INTERRUPTED, EXIT_TERMINATED):
        for stream in (sys.stdout, sys.stderr):
            with contextlib.suppress(Exception):
                stream.flush()
        logging.shutdown()
        os._exit(code)
    sys.exit(code)
