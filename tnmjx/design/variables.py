"""The 17 continuous design variables, their bounds and units (SPEC section 6).

The order of :data:`CONTINUOUS` is the order of the continuous design vector
X used everywhere (optimizers, data sets, CSV columns):

    dx_1..dx_4, dy_1..dy_4, v_1..v_4, m_MU, r_thread, r_corner, L_net, L_ct
"""

from __future__ import annotations

import dataclasses

import numpy as np

from tnmjx.errors import DesignError


@dataclasses.dataclass(frozen=True)
class Real:
    """A bounded continuous variable.

    Attributes:
        name: the variable's name, as in SPEC section 6 (``"dx_1"``, ``"L_net"``).
        lower, upper: optimization bounds, inclusive.
        unit: SI unit.
        meaning: a short description.
    """

    name: str
    lower: float
    upper: float
    unit: str
    meaning: str

    @property
    def allowed(self) -> str:
        return f"[{self.lower:g}, {self.upper:g}] {self.unit}".rstrip()


def _group(prefix: str, lower: float, upper: float, unit: str, meaning: str) -> tuple[Real, ...]:
    return tuple(Real(f"{prefix}_{i}", lower, upper, unit, f"{meaning}, MU {i}") for i in range(1, 5))


CONTINUOUS: tuple[Real, ...] = (
    *_group("dx", -5.0, 5.0, "m", "aiming-point offset along i"),
    *_group("dy", -5.0, 5.0, "m", "aiming-point offset along j"),
    *_group("v", -1.0, 4.0, "m/s", "final-speed offset"),
    Real("m_MU", 2.0, 3.0, "kg", "MU dry mass"),
    Real("r_thread", 0.0005, 0.0015, "m", "net thread radius"),
    Real("r_corner", 0.0001, 0.0015, "m", "corner thread radius"),
    Real("L_net", 19.0, 25.0, "m", "net side length"),
    Real("L_ct", 0.5, 2.0, "m", "corner thread length"),
)

N_CONTINUOUS = len(CONTINUOUS)
NAMES: tuple[str, ...] = tuple(v.name for v in CONTINUOUS)
INDEX: dict[str, int] = {n: i for i, n in enumerate(NAMES)}
LOWER = np.array([v.lower for v in CONTINUOUS])
UPPER = np.array([v.upper for v in CONTINUOUS])


def validate_vector(x, *, exempt: frozenset[str] = frozenset()) -> np.ndarray:
    """Check a continuous design vector and return it as (17,) float.

    Args:
        x: sequence of 17 numbers in :data:`NAMES` order.
        exempt: names of variables allowed outside the optimization bounds
            (used by the study's baseline, whose L_ct lies outside them);
            such a value must still be finite and positive.

    Raises:
        DesignError: naming the first offending variable and its bounds.
    """
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DesignError("x", f"not a numeric vector ({exc})", f"{N_CONTINUOUS} numbers") from None
    if arr.shape != (N_CONTINUOUS,):
        raise DesignError(
            "x", f"wrong shape {arr.shape}", f"a vector of {N_CONTINUOUS} values {', '.join(NAMES)}"
        )
    for var, value in zip(CONTINUOUS, arr, strict=True):
        if not np.isfinite(value):
            raise DesignError(var.name, f"value {value} is not finite", var.allowed)
        if var.name in exempt:
            if var.name not in INDEX:
                raise DesignError("bounds_exempt", f"unknown variable {var.name!r}", ", ".join(NAMES))
            if value <= 0 and var.lower > 0:
                raise DesignError(var.name, f"value {value:g} must be positive", "> 0")
            continue
        if not (var.lower <= value <= var.upper):
            raise DesignError(var.name, f"value {value:g} is out of bounds", var.allowed)
    return arr


def normalize(x: np.ndarray) -> np.ndarray:
    """Map continuous vectors to [0, 1] by their bounds: (..., 17) -> (..., 17)."""
    return (np.asarray(x, dtype=float) - LOWER) / (UPPER - LOWER)


def denormalize(u: np.ndarray) -> np.ndarray:
    """Inverse of :func:`normalize`: (..., 17) in [0, 1] -> physical units."""
    return LOWER + np.asarray(u, dtype=float) * (UPPER - LOWER)
