"""Catalogues of the combinatorial design choices (SPEC section 6).

Thrusters, net materials and net shapes, and the 180 combinations built from
them in one fixed order: thruster-major, then material, then shape, with a
1-based index.  This module is the one source of these numbers; everything
else imports them.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
from functools import cache

import numpy as np

from tnmjx.errors import DesignError


@dataclasses.dataclass(frozen=True)
class Thruster:
    """A thruster of the catalogue.

    Attributes:
        number: 1-based catalogue number.
        F_max: maximum thrust magnitude, N.
        I_sp: specific impulse, s.
        m_T: thruster mass, kg (added to the MU dry mass).
    """

    number: int
    F_max: float
    I_sp: float
    m_T: float


@dataclasses.dataclass(frozen=True)
class Material:
    """A net-thread material of the catalogue.

    Attributes:
        number: 1-based catalogue number.
        E: Young's modulus, Pa.
        rho: density, kg/m^3.
        sigma_ult: ultimate tensile strength, Pa. **[choice]** the fibre's
            strength with no safety factor (SPEC section 6); a different
            value is set through :func:`with_sigma_ult` or a custom catalogue.
    """

    number: int
    E: float
    rho: float
    sigma_ult: float


@dataclasses.dataclass(frozen=True)
class NetShape:
    """A net shape: knots per side and closing-knot offset.

    Attributes:
        n_k: knots per side N_k (the net has N_k^2 knots).
        k_cls: closing-knot offset K_cls (SPEC section 2).
    """

    n_k: int
    k_cls: int

    @property
    def name(self) -> str:
        """A file-name-safe name, e.g. ``"nk11_kcls+1"``."""
        return f"nk{self.n_k}_kcls{self.k_cls:+d}"


THRUSTERS: tuple[Thruster, ...] = (
    Thruster(1, 8.9, 60.0, 0.37),
    Thruster(2, 3.6, 57.0, 0.023),
    Thruster(3, 6.1, 277.0, 0.6),
    Thruster(4, 5.5, 253.0, 0.48),
    Thruster(5, 6.0, 250.0, 0.25),
)

MATERIALS: tuple[Material, ...] = (
    Material(1, 70.0e9, 1390.0, 3.0e9),
    Material(2, 70.5e9, 1440.0, 2.9e9),
    Material(3, 112.4e9, 1440.0, 3.0e9),
)

#: Allowed closing-knot offsets per N_k (SPEC section 6).
K_CLS_RANGES: dict[int, tuple[int, ...]] = {
    9: (-2, -1, 0),
    11: (-2, -1, 0, 1),
    13: (-3, -2, -1, 0, 1),
}

#: The 12 net shapes, ordered by N_k then K_cls.
SHAPES: tuple[NetShape, ...] = tuple(
    NetShape(n_k, k) for n_k, ks in K_CLS_RANGES.items() for k in ks
)

N_COMBINATIONS = len(THRUSTERS) * len(MATERIALS) * len(SHAPES)

#: Names of the node features Z of a combination (k_comb = 7).
FEATURE_NAMES: tuple[str, ...] = ("F_max", "I_sp", "m_T", "E_n", "rho_n", "N_k", "K_cls")


def validate_shape(n_k: int, k_cls: int) -> NetShape:
    """Return the :class:`NetShape` for (N_k, K_cls) or raise a DesignError."""
    if isinstance(n_k, bool) or not isinstance(n_k, (int, np.integer)) or int(n_k) not in K_CLS_RANGES:
        raise DesignError("N_k", f"unknown knot count {n_k!r}", "one of 9, 11, 13")
    n_k = int(n_k)
    ks = K_CLS_RANGES[n_k]
    if isinstance(k_cls, bool) or not isinstance(k_cls, (int, np.integer)) or int(k_cls) not in ks:
        raise DesignError(
            "K_cls", f"{k_cls!r} is not allowed for N_k = {n_k}", f"integers {ks[0]}..{ks[-1]}"
        )
    return NetShape(n_k, int(k_cls))


def closing_knot_offset(n_k: int, k_cls: int) -> int:
    """Index c of the first closing knot along an edge (SPEC section 2).

    c = round((N_k - 1) / 3) + K_cls; its mirror is N_k - 1 - c.  No range
    check: see :func:`closing_knots` for the validated pair.
    """
    return int(round((n_k - 1) / 3)) + int(k_cls)


def closing_knots(n_k: int, k_cls: int) -> tuple[int, int]:
    """The two closing-knot indices (c, N_k - 1 - c) along an edge.

    Raises:
        DesignError: for a shape outside the catalogue.
    """
    shape = validate_shape(n_k, k_cls)
    c = closing_knot_offset(shape.n_k, shape.k_cls)
    return c, shape.n_k - 1 - c


def perimeter_points(n_k: int, k_cls: int) -> tuple[tuple[int, int], ...]:
    """The 12 perimeter anchor knots (a, b) of the closing thread, in order.

    The loop starts at corner (0, 0) (MU 1), runs along b = 0 to corner
    (N_k-1, 0), up a = N_k-1 to (N_k-1, N_k-1), back along b = N_k-1 to
    (0, N_k-1) and down a = 0; segment s joins point s to point s+1 (mod 12).
    """
    c, cm = closing_knots(n_k, k_cls)
    n = n_k - 1
    return (
        (0, 0), (c, 0), (cm, 0),
        (n, 0), (n, c), (n, cm),
        (n, n), (cm, n), (c, n),
        (0, n), (0, cm), (0, c),
    )


@dataclasses.dataclass(frozen=True)
class Combination:
    """One of the 180 combinations: thruster x material x shape.

    Attributes:
        index: 1-based index in the fixed enumeration order.
        thruster: the :class:`Thruster`.
        material: the :class:`Material`.
        shape: the :class:`NetShape`.
    """

    index: int
    thruster: Thruster
    material: Material
    shape: NetShape

    @property
    def features(self) -> np.ndarray:
        """Node features Z = [F_max, I_sp, m_T, E_n, rho_n, N_k, K_cls], (7,) float."""
        t, m, s = self.thruster, self.material, self.shape
        return np.array([t.F_max, t.I_sp, t.m_T, m.E, m.rho, s.n_k, s.k_cls], dtype=float)


@cache
def combinations() -> tuple[Combination, ...]:
    """All 180 combinations, thruster-major, then material, then shape."""
    return tuple(
        Combination(i + 1, t, m, s)
        for i, (t, m, s) in enumerate(itertools.product(THRUSTERS, MATERIALS, SHAPES))
    )


def combination(index: int) -> Combination:
    """The combination with 1-based ``index``; DesignError if unknown."""
    if isinstance(index, bool) or not isinstance(index, (int, np.integer)) or not (
        1 <= int(index) <= N_COMBINATIONS
    ):
        raise DesignError("combination", f"unknown combination index {index!r}", f"integers 1..{N_COMBINATIONS}")
    return combinations()[int(index) - 1]


def combination_index(thruster: int, material: int, n_k: int, k_cls: int) -> int:
    """1-based index of (thruster number, material number, N_k, K_cls)."""
    if isinstance(thruster, bool) or not isinstance(thruster, (int, np.integer)) or not (
        1 <= thruster <= len(THRUSTERS)
    ):
        raise DesignError("thruster", f"unknown thruster {thruster!r}", f"integers 1..{len(THRUSTERS)}")
    if isinstance(material, bool) or not isinstance(material, (int, np.integer)) or not (
        1 <= material <= len(MATERIALS)
    ):
        raise DesignError("material", f"unknown material {material!r}", f"integers 1..{len(MATERIALS)}")
    shape = validate_shape(n_k, k_cls)
    s = SHAPES.index(shape)
    return (int(thruster) - 1) * len(MATERIALS) * len(SHAPES) + (int(material) - 1) * len(SHAPES) + s + 1


def feature_matrix() -> np.ndarray:
    """Raw node features of all combinations, (180, 7) float, row i = index i+1."""
    return np.stack([c.features for c in combinations()])


def feature_bounds() -> tuple[np.ndarray, np.ndarray]:
    """Per-feature (min, max) over the catalogue, each (7,) float."""
    z = feature_matrix()
    return z.min(axis=0), z.max(axis=0)


def normalize_features(z: np.ndarray) -> np.ndarray:
    """Min-max normalise node features to [0, 1] over the catalogue.

    Args:
        z: (..., 7) raw features.

    Returns:
        (..., 7) features in [0, 1]; a feature constant over the catalogue
        maps to 0.
    """
    lo, hi = feature_bounds()
    span = np.where(hi > lo, hi - lo, 1.0)
    return (np.asarray(z, dtype=float) - lo) / span


def thread_limit(material: Material, radius: float) -> float:
    """Tension limit T_max = sigma_ult * pi * r^2 of a thread, N."""
    return material.sigma_ult * math.pi * radius**2
