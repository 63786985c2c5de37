"""A synthetic objective with a context-dependent best combination, for testing the recommender.

With z_k the normalised features of combination k and u in [0, 1]^n_x the
context,

    t(u)    = 0.5 + A (u - 0.5),                         (k,)  a target point in feature space
    f(k, u) = a ||z_k - t(u)||^2 + w ||u - c||^2,

so the best combination for a context is the one whose features lie nearest
t(u): it changes with u (the context interaction), and it is known exactly
(:meth:`SyntheticObjective.best`).  For each k the minimum over the box is a
bounded linear least-squares problem, so the joint optimum is known too
(:meth:`SyntheticObjective.optimum`).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import lsq_linear

from tnmjx.errors import DesignError


@dataclasses.dataclass(frozen=True, eq=False)
class SyntheticObjective:
    """f(k, u) = a ||z_k - t(u)||^2 + w ||u - c||^2, t(u) = 0.5 + A (u - 0.5).

    Attributes:
        features: (K, k) normalised node features z.
        mixing: (k, n_x) A.
        centre: (n_x,) c.
        a: weight of the combination term.
        w: weight of the continuous term.
    """

    features: np.ndarray
    mixing: np.ndarray
    centre: np.ndarray
    a: float = 1.0
    w: float = 0.5

    def __post_init__(self):
        z, m, c = (np.asarray(v, dtype=float) for v in (self.features, self.mixing, self.centre))
        if z.ndim != 2 or m.shape != (z.shape[1], c.shape[0]) or c.ndim != 1:
            raise DesignError("synthetic", f"inconsistent shapes {z.shape}, {m.shape}, {c.shape}",
                              "features (K, k), mixing (k, n_x), centre (n_x,)")
        for name, arr in (("features", z), ("mixing", m), ("centre", c)):
            arr.flags.writeable = False
            object.__setattr__(self, name, arr)

    @property
    def n_context(self) -> int:
        return int(self.centre.shape[0])

    def target(self, u: np.ndarray) -> np.ndarray:
        """t(u): (M, n_x) -> (M, k)."""
        return 0.5 + (np.asarray(u, dtype=float) - 0.5) @ self.mixing.T

    def __call__(self, nodes: np.ndarray, u: np.ndarray) -> np.ndarray:
        """f: nodes (M,) 0-based, u (M, n_x) -> (M,)."""
        u = np.atleast_2d(np.asarray(u, dtype=float))
        z = self.features[np.asarray(nodes, dtype=np.int64)]
        return self.a * np.sum((z - self.target(u)) ** 2, axis=1) + self.w * np.sum((u - self.centre) ** 2, axis=1)

    def values(self, u: np.ndarray) -> np.ndarray:
        """f of every combination: u (M, n_x) -> (M, K)."""
        u = np.atleast_2d(np.asarray(u, dtype=float))
        t = self.target(u)
        comb = self.a * np.sum((self.features[None] - t[:, None]) ** 2, axis=2)
        return comb + self.w * np.sum((u - self.centre) ** 2, axis=1, keepdims=True)

    def best(self, u: np.ndarray) -> np.ndarray:
        """The best combination per context: (M, n_x) -> (M,) int."""
        return np.argmin(self.values(u), axis=1)

    def optimum(self) -> tuple[float, int, np.ndarray]:
        """(f*, k*, u* (n_x,)): the joint minimum over combinations and u in [0, 1]^n_x."""
        n_x = self.n_context
        sa, sw = np.sqrt(self.a), np.sqrt(self.w)
        lhs = np.vstack([sa * self.mixing, sw * np.eye(n_x)])
        best = (np.inf, -1, None)
        for k, z in enumerate(self.features):
            rhs = np.concatenate([sa * (z - 0.5 + 0.5 * self.mixing.sum(axis=1)), sw * self.centre])
            res = lsq_linear(lhs, rhs, bounds=(0.0, 1.0), tol=1e-12, method="bvls")
            f = float(self(np.array([k]), res.x[None])[0])
            if f < best[0]:
                best = (f, k, np.asarray(res.x))
        return best


def synthetic_objective(features: np.ndarray, n_context: int, seed: int, *, strength: float = 0.8,
                        a: float = 1.0, w: float = 0.5) -> SyntheticObjective:
    """A random instance: each feature's target moves with two context variables.

    Args:
        features: (K, k) normalised features.
        n_context: n_x.
        seed: seeds A and c.
        strength: scale of A (how far the best combination moves across the box).
        a, w: term weights.
    """
    features = np.asarray(features, dtype=float)
    rng = np.random.default_rng(seed)
    k = features.shape[1]
    mixing = np.zeros((k, n_context))
    for r in range(k):
        cols = rng.choice(n_context, size=min(2, n_context), replace=False)
        mixing[r, cols] = strength * rng.choice([-1.0, 1.0], size=cols.size)
    centre = rng.uniform(0.2, 0.8, n_context)
    return SyntheticObjective(features, mixing, centre, a, w)
