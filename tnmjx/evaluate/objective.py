"""The objective f_MU and the constraint violation (SPEC sections 7 and 9).

    f_MU = m_prop                                                 if success
         = ln((I_CQI - 2.5)^2 + 1) + ln((N_L - 12)^2 + 1) + beta   otherwise

    v    = max(0, I_CQI - 2.5) + |N_L - 12|          (feasible iff v = 0)

beta is a constant that puts every failure above every success.  SPEC fixes
it at 1.5 x the largest fuel mass of a successful capture in the training
data set (:func:`beta_from_fuel`, :func:`beta_from_store`); until such a data
set exists the documented default :data:`BETA_DEFAULT` = 1.0 kg is used
**[choice]**: the baseline capture burns about 0.15 kg, so 1 kg is well above
any fuel seen.  A tension or numerical failure carries I_CQI = 50, N_L = 0
(SPEC section 5), so it scores ln(47.5^2 + 1) + ln(145) + beta like any
other failure of those values.

The logarithms are taken element by element with the C library's ``log``
(:func:`math.log`), not numpy's vectorised ``np.log``: numpy picks its log
kernel by the CPU's SIMD extensions at run time.  On a host without AVX-512
its float64 log gives the C library's bits (checked on 10^6 arguments); with
AVX-512 it runs Intel's SVML kernel, which can differ in the last bit.  One
objective of the paper survey's 3,000, computed on an earlier host, was
4.380278291527404; computed on an AVX2 host, 4.3802782915274046.  An
objective must not depend on the host: the recommender's data set, its
digest and the checkpoints trained from it are resumed on whichever machine
a study continues.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from tnmjx.errors import DesignError

#: beta used until a training data set exists, kg **[choice]** (see the module doc).
BETA_DEFAULT = 1.0
#: SPEC section 7: beta = BETA_FACTOR x the largest successful fuel mass of the training data.
BETA_FACTOR = 1.5


@dataclasses.dataclass(frozen=True, kw_only=True)
class ObjectiveConfig:
    """Constants of f_MU and of the constraint violation.

    Attributes:
        beta: failure offset, kg (default :data:`BETA_DEFAULT`).
        cqi_limit: success needs I_CQI <= cqi_limit (2.5, SPEC section 5).
        n_segments: success needs N_L = n_segments (12).
    """

    beta: float = BETA_DEFAULT
    cqi_limit: float = 2.5
    n_segments: int = 12

    def __post_init__(self):
        for name in ("beta", "cqi_limit"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
                raise DesignError(name, f"value {value!r} must be a finite number >= 0", ">= 0")
        if isinstance(self.n_segments, bool) or not isinstance(self.n_segments, int) or self.n_segments < 1:
            raise DesignError("n_segments", f"value {self.n_segments!r} must be a positive integer", "integers >= 1")


def objective(fuel, cqi, n_locked, success, config: ObjectiveConfig | None = None) -> np.ndarray:
    """f_MU of SPEC section 7.

    Args:
        fuel: (B,) propellant mass m_prop, kg.
        cqi: (B,) I_CQI.
        n_locked: (B,) locked closing segments N_L.
        success: (B,) bool, the simulator's success flag (I_CQI <= 2.5, N_L = 12, no failure).
        config: the constants (default :class:`ObjectiveConfig`).

    Returns:
        (B,) float, kg for a success, beta-offset log penalties otherwise.
    """
    c = ObjectiveConfig() if config is None else config
    fuel, cqi, n_locked = (np.asarray(a, dtype=float) for a in (fuel, cqi, n_locked))
    success = np.asarray(success, dtype=bool)
    penalty = _log((cqi - c.cqi_limit) ** 2 + 1.0) + _log((n_locked - c.n_segments) ** 2 + 1.0) + c.beta
    return np.where(success, fuel, penalty)


def _log(a: np.ndarray) -> np.ndarray:
    """ln, element by element through :func:`math.log` (the same bits on every host; see the module doc)."""
    a = np.asarray(a, dtype=float)
    return np.array([math.log(v) for v in a.ravel().tolist()], dtype=float).reshape(a.shape)


def violation(cqi, n_locked, config: ObjectiveConfig | None = None) -> np.ndarray:
    """Total constraint violation v = max(0, I_CQI - 2.5) + |N_L - 12|, (B,) float (SPEC section 9)."""
    c = ObjectiveConfig() if config is None else config
    cqi, n_locked = np.asarray(cqi, dtype=float), np.asarray(n_locked, dtype=float)
    return np.maximum(0.0, cqi - c.cqi_limit) + np.abs(n_locked - c.n_segments)


def beta_from_fuel(fuel, success, factor: float = BETA_FACTOR) -> float:
    """beta = factor x the largest fuel mass among the successes (SPEC section 7).

    Args:
        fuel: (N,) kg.  success: (N,) bool.  factor: 1.5 in SPEC.

    Raises:
        DesignError: when no evaluation succeeded (beta is then undefined).
    """
    fuel = np.asarray(fuel, dtype=float)
    success = np.asarray(success, dtype=bool)
    ok = success & np.isfinite(fuel)
    if not ok.any():
        raise DesignError("beta", "the data set holds no successful capture to take the largest fuel mass from",
                          "a data set with at least one success")
    return float(factor * fuel[ok].max())


def beta_from_store(store, factor: float = BETA_FACTOR) -> float:
    """beta from every successful evaluation held by a :class:`~tnmjx.evaluate.store.Store`."""
    fuel, success = store.fuel_and_success()
    return beta_from_fuel(fuel, success, factor)
