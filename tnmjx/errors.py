"""Exceptions raised by tnmjx.

Every error about bad input names the offending field and, where there is
one, the allowed range, so that a user who mistyped a design or a config can
fix it from the message alone.
"""

from __future__ import annotations


class TnmjxError(Exception):
    """Base class of every error raised on purpose by tnmjx."""


class DesignError(TnmjxError, ValueError):
    """A design, a scenario or a config value is malformed or out of range.

    Attributes:
        field: name of the offending field (e.g. ``"L_net"`` or ``"dx[2]"``).
        allowed: human-readable allowed range or set, or ``None``.
    """

    def __init__(self, field: str, message: str, allowed: str | None = None):
        self.field = field
        self.allowed = allowed
        text = f"{field}: {message}"
        if allowed is not None:
            text += f" (allowed: {allowed})"
        super().__init__(text)


class RenderError(TnmjxError):
    """No image can be made here: MuJoCo could not create an OpenGL context with the backend that
    ``MUJOCO_GL`` names (read once, when :mod:`mujoco` is first imported)."""


class BudgetExhausted(TnmjxError):
    """A wall-clock budget ran out.

    Raised between units of work (an evaluator's batch, an optimizer's
    iteration) once the budget's deadline has passed; everything finished so
    far is already saved (the evaluation store, the optimizer checkpoint), so
    running the same command again resumes where it stopped.
    """
