"""Mixed search spaces for the optimizers: continuous, integer and set-valued discrete variables.

A :class:`Space` is an ordered tuple of typed variables.  Every variable is
coded as one real coordinate of the particle vector:

* :class:`Real` -- a continuous value in ``[lower, upper]``;
* :class:`Integer` -- a uniform integer in ``lower..upper`` (feasible values
  ``lower, lower+1, ..., upper``);
* :class:`Discrete` -- a set-valued discrete variable with an explicit sorted
  tuple of feasible values (not necessarily equally spaced);
* :class:`Choice` -- a categorical variable, coded by the 0-based index of its
  option (a set-valued discrete variable whose feasible values are
  ``0..n-1``; the order of the options is the order the optimizer sees).

MDPSO (SPEC section 9) moves discrete coordinates like continuous ones and
then snaps them to a feasible value; the snapping helpers live here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from typing import Any

import numpy as np

from tnmjx.errors import DesignError


@dataclasses.dataclass(frozen=True)
class Real:
    """A continuous variable in ``[lower, upper]``."""

    name: str
    lower: float
    upper: float

    def __post_init__(self):
        if not (np.isfinite(self.lower) and np.isfinite(self.upper) and self.lower < self.upper):
            raise DesignError(self.name, f"bad bounds [{self.lower}, {self.upper}]", "finite lower < upper")

    @property
    def values(self) -> None:
        return None


@dataclasses.dataclass(frozen=True)
class Integer:
    """A uniform integer variable with feasible values ``lower..upper`` (inclusive)."""

    name: str
    lower: int
    upper: int

    def __post_init__(self):
        if int(self.lower) != self.lower or int(self.upper) != self.upper or not self.lower < self.upper:
            raise DesignError(self.name, f"bad integer bounds {self.lower}..{self.upper}", "integers lower < upper")

    @property
    def values(self) -> np.ndarray:
        return np.arange(int(self.lower), int(self.upper) + 1, dtype=float)


@dataclasses.dataclass(frozen=True)
class Discrete:
    """A set-valued discrete variable: one of ``values`` (finite, at least two, stored sorted)."""

    name: str
    feasible: tuple[float, ...]

    def __post_init__(self):
        vals = np.unique(np.asarray(self.feasible, dtype=float))
        if vals.size < 2 or not np.all(np.isfinite(vals)):
            raise DesignError(self.name, f"bad feasible set {self.feasible!r}", "at least two distinct finite values")
        object.__setattr__(self, "feasible", tuple(float(v) for v in vals))

    @property
    def lower(self) -> float:
        return self.feasible[0]

    @property
    def upper(self) -> float:
        return self.feasible[-1]

    @property
    def values(self) -> np.ndarray:
        return np.array(self.feasible)


@dataclasses.dataclass(frozen=True)
class Choice:
    """A categorical variable, coded by the 0-based index into ``options`` (at least two)."""

    name: str
    options: tuple[Any, ...]

    def __post_init__(self):
        if len(self.options) < 2:
            raise DesignError(self.name, f"needs at least two options, got {len(self.options)}", ">= 2 options")
        object.__setattr__(self, "options", tuple(self.options))

    @property
    def lower(self) -> float:
        return 0.0

    @property
    def upper(self) -> float:
        return float(len(self.options) - 1)

    @property
    def values(self) -> np.ndarray:
        return np.arange(len(self.options), dtype=float)


Variable = Real | Integer | Discrete | Choice


def _readonly(a: np.ndarray) -> np.ndarray:
    a = np.array(a)
    a.flags.writeable = False
    return a


@dataclasses.dataclass(frozen=True)
class Space:
    """An ordered mixed search space.

    Attributes:
        variables: the typed variables, in coordinate order.
        lower, upper: (N_v,) float bounds of the coded coordinates (derived).
        discrete: (N_v,) bool, True for Integer / Discrete / Choice (derived).
    """

    variables: tuple[Variable, ...]
    lower: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    upper: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)
    discrete: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self):
        variables = tuple(self.variables)
        if not variables:
            raise DesignError("space", "no variables", ">= 1 variable")
        names = [v.name for v in variables]
        if len(set(names)) != len(names):
            raise DesignError("space", f"duplicate variable names in {names}")
        object.__setattr__(self, "variables", variables)
        object.__setattr__(self, "lower", _readonly([float(v.lower) for v in variables]))
        object.__setattr__(self, "upper", _readonly([float(v.upper) for v in variables]))
        object.__setattr__(self, "discrete", _readonly([not isinstance(v, Real) for v in variables]))

    # -- shape --------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of coded coordinates N_v."""
        return len(self.variables)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(v.name for v in self.variables)

    @property
    def discrete_index(self) -> np.ndarray:
        """Column indices of the discrete variables, (N_d,) int."""
        return np.flatnonzero(self.discrete)

    @property
    def n_values(self) -> np.ndarray:
        """Number of feasible values n_j of each discrete variable, (N_d,) int."""
        return np.array([len(self.variables[j].values) for j in self.discrete_index], dtype=int)

    def fingerprint(self) -> list[Any]:
        """A JSON-ready description used to check that a checkpoint matches the problem."""
        out: list[Any] = []
        for v in self.variables:
            if isinstance(v, Real):
                out.append(["real", v.name, v.lower, v.upper])
            elif isinstance(v, Integer):
                out.append(["integer", v.name, int(v.lower), int(v.upper)])
            elif isinstance(v, Discrete):
                out.append(["discrete", v.name, list(v.feasible)])
            else:
                out.append(["choice", v.name, len(v.options)])
        return out

    # -- checks ---------------------------------------------------------------
    def validate(self, x: np.ndarray, *, field: str = "x", feasible_discrete: bool = True) -> np.ndarray:
        """Check a population (or one vector) against the space.

        Args:
            x: (P, N_v) or (N_v,) coded values.
            field: the name used in error messages.
            feasible_discrete: also require discrete coordinates to hold feasible values.

        Returns:
            ``x`` as a float array of the same shape.

        Raises:
            DesignError: wrong shape, non-finite values, out of bounds or an
                infeasible discrete value, naming the first offending variable.
        """
        try:
            arr = np.asarray(x, dtype=float)
        except (TypeError, ValueError) as exc:
            raise DesignError(field, f"not numeric ({exc})", f"(P, {self.n}) numbers") from None
        if arr.ndim not in (1, 2) or arr.shape[-1] != self.n:
            raise DesignError(field, f"wrong shape {arr.shape}", f"(P, {self.n}) or ({self.n},) for {self.names}")
        a2 = arr.reshape(-1, self.n)
        for j, var in enumerate(self.variables):
            col = a2[:, j]
            if not np.all(np.isfinite(col)):
                raise DesignError(var.name, "value is not finite", f"[{var.lower:g}, {var.upper:g}]")
            if np.any(col < var.lower) or np.any(col > var.upper):
                bad = col[(col < var.lower) | (col > var.upper)][0]
                raise DesignError(var.name, f"value {bad:g} is out of bounds", f"[{var.lower:g}, {var.upper:g}]")
            if feasible_discrete and self.discrete[j] and not np.all(np.isin(col, var.values)):
                bad = col[~np.isin(col, var.values)][0]
                raise DesignError(var.name, f"value {bad:g} is not a feasible value", _allowed(var))
        return arr

    # -- discrete snapping ----------------------------------------------------
    def snap_nearest(self, x: np.ndarray) -> np.ndarray:
        """Set every discrete coordinate to its nearest feasible value.

        Shapes: (P, N_v) -> (P, N_v); continuous columns are returned unchanged.
        Ties (a value exactly halfway) go to the lower feasible value.
        """
        out = np.array(x, dtype=float, copy=True)
        for j in self.discrete_index:
            vals = self.variables[j].values
            out[:, j] = vals[_nearest_index(vals, out[:, j])]
        return out

    def snap_bracket(self, x: np.ndarray, j: int, side: np.ndarray) -> np.ndarray:
        """The lower or upper of the two feasible values bracketing ``x[:, j]``.

        The bracket of a value x is (the largest feasible value <= x, the next
        feasible value); at the top of the set both are the top value.  For a
        uniform integer this is ``floor(x)`` or ``floor(x) + 1``, so choosing
        the upper one when ``r >= 0.5`` for uniform r is ``round(floor(x) + r)``.

        Args:
            x: (P, N_v) coded values.
            j: a discrete column.
            side: (P,) bool, True to take the upper bracket value.

        Returns:
            (P,) feasible values of variable j.
        """
        vals = self.variables[j].values
        lo = np.clip(np.searchsorted(vals, x[:, j], side="right") - 1, 0, len(vals) - 1)
        hi = np.minimum(lo + 1, len(vals) - 1)
        return vals[np.where(side, hi, lo)]

    # -- decoding -------------------------------------------------------------
    def decode(self, x: np.ndarray) -> dict[str, Any]:
        """One coded vector (N_v,) -> {name: value}, integers as int and choices as their option."""
        x = np.asarray(x, dtype=float)
        out: dict[str, Any] = {}
        for v, value in zip(self.variables, x, strict=True):
            if isinstance(v, Integer):
                out[v.name] = int(round(value))
            elif isinstance(v, Choice):
                out[v.name] = v.options[int(round(value))]
            else:
                out[v.name] = float(value)
        return out


def _allowed(var: Variable) -> str:
    if isinstance(var, Integer):
        return f"integers {int(var.lower)}..{int(var.upper)}"
    if isinstance(var, Choice):
        return f"option indices 0..{len(var.options) - 1}"
    vals = var.values
    if len(vals) > 8:
        return f"{len(vals)} values in [{vals[0]:g}, {vals[-1]:g}]"
    return ", ".join(f"{v:g}" for v in vals)


def _nearest_index(vals: np.ndarray, col: np.ndarray) -> np.ndarray:
    """Index of the nearest value in sorted ``vals`` for each entry of ``col`` (ties go low)."""
    hi = np.clip(np.searchsorted(vals, col, side="left"), 1, len(vals) - 1)
    lo = hi - 1
    return np.where(np.abs(col - vals[lo]) <= np.abs(vals[hi] - col), lo, hi)


def make_space(variables: Sequence[Variable]) -> Space:
    """A :class:`Space` from a sequence of variables."""
    return Space(tuple(variables))
