"""Inference: least-squares node scores and the GNN recommender of GNN-aided MDPSO (SPEC sections 8, 9).

Node scores.  Given a predicted edge flow F on a complete graph of n nodes,
the least-squares potential

    Phi = argmin_{sum Phi = 0} sum_{i, j} (Phi_i - Phi_j - F_ij)^2

solves the graph-Laplacian system (n I - 1 1^T) Phi = div F with
div F_i = sum_j (F_ij - F_ji) / 2; on the complete graph the Laplacian acts
as n I on zero-mean vectors, so

    Phi_i = (1/n) sum_j (F_ij - F_ji) / 2,   = (1/n) sum_j F_ij  for antisymmetric F.

If F is a consistent flow, F_ij = s_i - s_j, this is s_i - mean(s): exact
recovery (up to the constant) for any n.  The recommended node is argmin Phi.

Neighbourhood.  Combinations are made of attributes (tether-net: thruster,
material, net shape; each a group of feature columns).  The neighbourhood of
combination c is its ``k_near`` nearest others ordered by (number of
attributes that differ, Euclidean distance of normalised features, index):
first every combination that differs from c in one attribute only, then the
nearest ones differing in more.  For features without attribute groups each
column is its own attribute.

Subgraph around a particle's cached combination c: {c}, ``n_near`` nodes
drawn without replacement from c's neighbourhood, and ``n_sn - 1 - n_near``
further nodes drawn uniformly from all other combinations (exploration).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence

import numpy as np

from tnmjx.errors import DesignError
from tnmjx.recommend.checkpoint import TrainedModel

#: Feature-column groups of the tether-net attributes: thruster (F_max, I_sp, m_T), material (E_n, rho_n),
#: net shape (N_k, K_cls); the column order of :data:`tnmjx.design.FEATURE_NAMES`.
TETHERNET_GROUPS: tuple[tuple[int, ...], ...] = ((0, 1, 2), (3, 4), (5, 6))


def least_squares_scores(flow: np.ndarray) -> np.ndarray:
    """Phi_i = (1/n) sum_j (F_ij - F_ji) / 2 (see the module docstring); zero mean over each graph.

    Shapes: flow (..., n, n) -> (..., n).
    """
    f = np.asarray(flow, dtype=float)
    if f.ndim < 2 or f.shape[-1] != f.shape[-2]:
        raise DesignError("flow", f"wrong shape {f.shape}", "(..., n, n)")
    return 0.5 * (f - np.swapaxes(f, -1, -2)).mean(axis=-1)


def _normalise(features: np.ndarray) -> np.ndarray:
    lo, hi = features.min(axis=0), features.max(axis=0)
    return (features - lo) / np.where(hi > lo, hi - lo, 1.0)


def neighbourhood(features: np.ndarray, k_near: int,
                  groups: Sequence[Sequence[int]] | None = None) -> np.ndarray:
    """(K, k_near) each combination's neighbours, ordered by (attributes differing, distance, index).

    Args:
        features: (K, k) raw features.
        k_near: neighbours per combination (< K).
        groups: feature columns of each attribute (default: one attribute per column).
    """
    z = np.asarray(features, dtype=float)
    n = z.shape[0]
    if not 1 <= k_near < n:
        raise DesignError("k_near", f"invalid value {k_near!r}", f"1..{n - 1}")
    groups = [(j,) for j in range(z.shape[1])] if groups is None else [tuple(g) for g in groups]
    differ = np.zeros((n, n))
    for g in groups:
        differ += np.any(z[:, None, list(g)] != z[None, :, list(g)], axis=-1)
    zn = _normalise(z)
    dist = np.linalg.norm(zn[:, None, :] - zn[None, :, :], axis=-1)
    np.fill_diagonal(differ, np.inf)
    idx = np.broadcast_to(np.arange(n), (n, n))
    order = np.lexsort((idx, dist, differ), axis=-1)
    return order[:, :k_near]


def sample_subgraphs(cached: np.ndarray, neighbours: np.ndarray, n_combinations: int, n_sn: int, n_near: int,
                     rng: np.random.Generator) -> np.ndarray:
    """Subgraphs around cached combinations, the cached one first.

    Args:
        cached: (P,) 0-based combinations.
        neighbours: (K, k_near) from :func:`neighbourhood`.
        n_combinations: K.
        n_sn: nodes per subgraph.
        n_near: nodes from the neighbourhood (the rest, n_sn - 1 - n_near, uniformly from the others).
        rng: generator.

    Returns:
        (P, n_sn) int, distinct per row; column 0 is ``cached``.
    """
    c = np.asarray(cached, dtype=np.int64)
    p, k_near = c.shape[0], neighbours.shape[1]
    if not (2 <= n_sn <= n_combinations and 0 <= n_near <= min(k_near, n_sn - 1)):
        raise DesignError("n_sn", f"subgraph of {n_sn} with {n_near} near nodes",
                          f"2 <= n_sn <= {n_combinations}, 0 <= n_near <= min({k_near}, n_sn - 1)")
    near = neighbours[c]
    pick = np.argsort(rng.random((p, k_near)), axis=1)[:, :n_near]
    near = np.take_along_axis(near, pick, axis=1)
    keys = rng.random((p, n_combinations))
    rows = np.arange(p)[:, None]
    keys[rows, near] = np.inf
    keys[np.arange(p), c] = np.inf
    far = np.argsort(keys, axis=1)[:, :n_sn - 1 - n_near]
    return np.concatenate([c[:, None], near, far], axis=1)


@dataclasses.dataclass(frozen=True, eq=False)
class GNNRecommender:
    """The GNN-NavCo recommender; implements :class:`tnmjx.optimize.encodings.Recommender`.

    For all P particles at once: sample a subgraph around each cached
    combination (:func:`sample_subgraphs`), run the network once on the
    (P, n_sn) batch with each particle's normalised continuous vector as the
    context, recover the least-squares scores Phi and pick argmin Phi.

    Attributes:
        model: the trained network.
        features: (K, k) raw node features, row r = combination ``r + base``.
        lower, upper: (n_x,) bounds of the continuous variables (the context is (x - lower) / (upper - lower)).
        n_sn: subgraph size (SPEC: 30).
        n_near: nodes drawn from the neighbourhood.
        k_near: neighbourhood size.
        groups: attribute column groups (:data:`TETHERNET_GROUPS` for the tether-net).
        base: index of the first combination (1 for the tether-net catalogue, 0 for psig20).
        precision: ``"float32"`` (exact) or ``"bfloat16"`` GEMMs in the pair decoder
            (see :meth:`tnmjx.recommend.model.EdgeFlowNet.node_potentials`).
        compiled: run the pair decoder through ``torch.compile`` (seconds of compilation on the
            first call per subgraph size and precision).
    """

    model: TrainedModel
    features: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    n_sn: int = 30
    n_near: int = 14
    k_near: int = 20
    groups: tuple[tuple[int, ...], ...] | None = None
    base: int = 1
    precision: str = "float32"
    compiled: bool = False
    neighbours: np.ndarray = dataclasses.field(init=False, repr=False)
    z_norm: np.ndarray = dataclasses.field(init=False, repr=False)

    def __post_init__(self):
        z = np.asarray(self.features, dtype=float)
        lo, hi = np.asarray(self.lower, dtype=float), np.asarray(self.upper, dtype=float)
        cfg = self.model.config
        if z.ndim != 2 or z.shape[1] != cfg.n_features:
            raise DesignError("features", f"shape {z.shape} for a model of {cfg.n_features} features",
                              f"(K, {cfg.n_features})")
        if self.precision not in ("float32", "bfloat16"):
            raise DesignError("precision", f"unknown precision {self.precision!r}", "float32, bfloat16")
        if lo.shape != (cfg.n_context,) or hi.shape != lo.shape or np.any(hi <= lo):
            raise DesignError("bounds", f"shapes {lo.shape}, {hi.shape} for {cfg.n_context} continuous variables",
                              f"({cfg.n_context},) each with upper > lower")
        object.__setattr__(self, "features", z)
        object.__setattr__(self, "lower", lo)
        object.__setattr__(self, "upper", hi)
        object.__setattr__(self, "neighbours", neighbourhood(z, min(self.k_near, z.shape[0] - 1), self.groups))
        object.__setattr__(self, "z_norm", self.model.normalize_features(z))

    def subgraphs(self, cached: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """(P, n_sn) 0-based nodes around the (base-indexed) cached combinations."""
        c = np.asarray(cached, dtype=np.int64) - self.base
        if np.any(c < 0) or np.any(c >= self.features.shape[0]):
            raise DesignError("cached", "unknown combination index",
                              f"{self.base}..{self.base + self.features.shape[0] - 1}")
        return sample_subgraphs(c, self.neighbours, self.features.shape[0], self.n_sn, self.n_near, rng)

    def context(self, x: np.ndarray) -> np.ndarray:
        """Physical continuous vectors (P, n_x) -> normalised contexts in [0, 1]."""
        return np.clip((np.asarray(x, dtype=float) - self.lower) / (self.upper - self.lower), 0.0, 1.0)

    def rank(self, x: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """Scores Phi (P, n) of 0-based ``nodes`` (P, n) under physical contexts x (P, n_x)."""
        return self.model.node_scores(self.z_norm[nodes], self.context(x), normalized=True,
                                      precision=self.precision, compiled=self.compiled)

    def __call__(self, x: np.ndarray, cached: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        nodes = self.subgraphs(cached, rng)
        phi = self.rank(np.atleast_2d(x), nodes)
        return nodes[np.arange(nodes.shape[0]), np.argmin(phi, axis=1)] + self.base


def node_scorer(model: TrainedModel, features: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                base: int = 1) -> Callable[[np.ndarray, np.ndarray], np.ndarray]:
    """A ``score(x_q, nodes) -> Phi`` for :class:`tnmjx.optimize.encodings.SubgraphRecommender` (one particle).

    Shapes: x_q (n_x,) physical, nodes (n,) base-indexed -> (n,).
    """
    z = model.normalize_features(np.asarray(features, dtype=float))
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)

    def score(xq: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        u = np.clip((np.asarray(xq, dtype=float) - lo) / (hi - lo), 0.0, 1.0)
        return model.node_scores(z[np.asarray(nodes) - base][None], u[None], normalized=True)[0]

    return score


def tethernet_recommender(model: TrainedModel, *, n_sn: int = 30, n_near: int = 14, k_near: int = 17) -> GNNRecommender:
    """The recommender over the 180 tether-net combinations (17 continuous variables, indices 1..180).

    The default neighbourhood (k_near = 17) is exactly the combinations that differ in one attribute:
    4 other thrusters, 2 other materials, 11 other net shapes.
    """
    from tnmjx.design import catalogue, variables

    return GNNRecommender(model, catalogue.feature_matrix(), variables.LOWER, variables.UPPER, n_sn, n_near, k_near,
                          TETHERNET_GROUPS, 1)
