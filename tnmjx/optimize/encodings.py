"""Problem encodings of a continuous-plus-combination design space (SPEC section 9).

Two encodings of the same problem, consumed by :func:`tnmjx.optimize.minimize`:

(a) :class:`RecommenderEncoding` -- MDPSO over the continuous variables only;
    every particle carries a cached combination (the state's per-particle
    label).  After each particle update a :data:`Recommender` picks each
    particle's new combination from its continuous vector and its cached one
    (the GNN-NavCo recommender plugs in here); then f(Z*_q, X_q) is evaluated.
(b) :class:`IntegerEncoding` -- the plain baseline: the combination is one
    more coordinate, an integer under MDPSO's discrete update.

Both draw their initial population from one seeded quasi-random sample of
the continuous variables plus the combination coordinate: (b) uses it as is,
(a) takes its continuous columns as the particles and its last column as the
initial cached combinations, so both start from the same designs.

:func:`tethernet_recommender_encoding` and :func:`tethernet_integer_encoding`
build them for the tether-net study from a batched :class:`Evaluator` of
:class:`tnmjx.design.Design` objects (17 continuous variables, combination
1..180).  :class:`AnalyticEvaluator` is an analytic stand-in for the
simulator-backed evaluator, for tests and benchmarks.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

import numpy as np

from tnmjx.design import Design, catalogue, variables
from tnmjx.errors import DesignError
from tnmjx.optimize.mdpso import initial_population
from tnmjx.optimize.problems import Evaluation
from tnmjx.optimize.space import Integer, Real, Space

#: (X (P, n), combos (P,) int) -> (f (P,), v (P,)): a batched objective of continuous vectors and combinations.
BatchFn = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@runtime_checkable
class Evaluator(Protocol):
    """The batched tether-net evaluator the encodings consume.

    Called with a list of B designs, it returns ``(f, v)``, two (B,) float
    arrays: the objective f_MU (SPEC section 7, NaN allowed for a failed
    simulation) and the total constraint violation
    v = max(0, I_CQI - 2.5) + |N_L - 12| (feasible iff v = 0).
    """

    def __call__(self, designs: Sequence[Design]) -> tuple[np.ndarray, np.ndarray]: ...


@runtime_checkable
class Recommender(Protocol):
    """Picks each particle's combination.

    Args:
        x: (P, n) continuous vectors of the particles (physical units).
        cached: (P,) int, each particle's cached combination.
        rng: the generator of this iteration.

    Returns:
        (P,) int, the new combinations (same indexing as ``cached``).
    """

    def __call__(self, x: np.ndarray, cached: np.ndarray, rng: np.random.Generator) -> np.ndarray: ...


# ---------------------------------------------------------------------------
# recommenders
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class KeepRecommender:
    """The trivial recommender: every particle keeps its cached combination."""

    def __call__(self, x: np.ndarray, cached: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        return np.array(cached, dtype=np.int64)


def _neighbours(features: np.ndarray, k: int) -> np.ndarray:
    """(K, k) indices of each node's k nearest other nodes in feature space (ties by index)."""
    d = np.linalg.norm(features[:, None, :] - features[None, :, :], axis=-1)
    np.fill_diagonal(d, np.inf)
    return np.argsort(d, axis=1, kind="stable")[:, :k]


@dataclasses.dataclass(frozen=True)
class RandomNeighbourRecommender:
    """With probability ``p_move`` a particle moves to a random one of its combination's k nearest neighbours.

    Attributes:
        features: (K, k_comb) normalised node features, row i = combination ``base + i``.
        k: neighbourhood size.
        p_move: probability of a move per particle and iteration.
        base: index of the first combination (1 for the tether-net catalogue).
    """

    features: np.ndarray
    k: int = 5
    p_move: float = 0.5
    base: int = 1

    def __call__(self, x: np.ndarray, cached: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        nb = _neighbours(np.asarray(self.features, dtype=float), self.k)
        c = np.asarray(cached, dtype=np.int64) - self.base
        move = rng.random(c.shape[0]) < self.p_move
        pick = nb[c, rng.integers(self.k, size=c.shape[0])]
        return np.where(move, pick, c) + self.base


@dataclasses.dataclass(frozen=True)
class SubgraphRecommender:
    """SPEC section 9's recommendation step with a pluggable node scorer.

    For each particle q: sample ``n_sn - 1`` distinct nodes among the
    ``k_near`` nearest neighbours of its cached combination Z*_q, form the
    subgraph {Z*_q, samples}, score its nodes with ``score(x_q, nodes)``
    (lower is better; the GNN's least-squares node scores Phi plug in here)
    and return the best node.

    Attributes:
        score: (x_q (n,), nodes (n_sn,) int combination indices) -> (n_sn,) scores.
        features: (K, k_comb) normalised node features, row i = combination ``base + i``.
        n_sn: subgraph size.
        k_near: neighbourhood the other nodes are drawn from.
        base: index of the first combination.
    """

    score: Callable[[np.ndarray, np.ndarray], np.ndarray]
    features: np.ndarray
    n_sn: int = 6
    k_near: int = 12
    base: int = 1

    def __call__(self, x: np.ndarray, cached: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if not 2 <= self.n_sn <= self.k_near + 1:
            raise DesignError("n_sn", f"invalid subgraph size {self.n_sn}", f"2..{self.k_near + 1}")
        nb = _neighbours(np.asarray(self.features, dtype=float), self.k_near)
        out = np.empty(len(cached), dtype=np.int64)
        for q, c in enumerate(np.asarray(cached, dtype=np.int64)):
            others = rng.choice(nb[c - self.base], size=self.n_sn - 1, replace=False) + self.base
            nodes = np.concatenate([[c], others])
            out[q] = nodes[int(np.argmin(self.score(x[q], nodes)))]
        return out


# ---------------------------------------------------------------------------
# encodings
# ---------------------------------------------------------------------------
def _check_combos(combos, n: int, base: int, p: int) -> np.ndarray:
    arr = np.asarray(combos)
    if arr.shape != (p,):
        raise DesignError("combination", f"wrong shape {arr.shape}", f"({p},), one per particle")
    if not np.all(arr == np.round(arr)) or np.any(arr < base) or np.any(arr > base + n - 1):
        bad = arr[(arr != np.round(arr)) | (arr < base) | (arr > base + n - 1)][0]
        raise DesignError("combination", f"unknown combination index {bad!r}", f"integers {base}..{base + n - 1}")
    return arr.astype(np.int64)


def _joint_space(continuous: Space, n: int, base: int) -> Space:
    return Space((*continuous.variables, Integer("x_int", base, base + n - 1)))


@dataclasses.dataclass(frozen=True)
class RecommenderEncoding:
    """Encoding (a): continuous particles with a per-particle cached combination chosen by a recommender.

    Attributes:
        name: problem name (used in checkpoints).
        space: the continuous variables only.
        n_combinations: number of combinations K; valid indices ``base..base+K-1``.
        fn: batched objective (X (P, n), combos (P,)) -> (f, v).
        recommender: see :class:`Recommender`.
        constrained: whether ``fn`` reports violations (picks MDPSO's constrained defaults).
        base: index of the first combination.
    """

    name: str
    space: Space
    n_combinations: int
    fn: BatchFn
    recommender: Recommender = KeepRecommender()
    constrained: bool = True
    base: int = 1

    def initial(self, n: int, seed: int, sampler: str) -> tuple[np.ndarray, np.ndarray]:
        """The shared initial sample's continuous columns (n, n_cont) and its combination column (n,)."""
        full = initial_population(_joint_space(self.space, self.n_combinations, self.base), n, seed, sampler)
        return full[:, :-1], full[:, -1].astype(np.int64)

    def evaluate(self, x, labels, rng, iteration) -> Evaluation:
        p = x.shape[0]
        # the initial population is evaluated with its sampled combinations; every later move asks the recommender
        combos = labels if iteration == 1 else self.recommender(x, np.array(labels), rng)
        combos = _check_combos(combos, self.n_combinations, self.base, p)
        f, v = self.fn(x, combos)
        return Evaluation(np.asarray(f, dtype=float), np.asarray(v, dtype=float), combos)


@dataclasses.dataclass(frozen=True)
class IntegerEncoding:
    """Encoding (b): the combination is the last coordinate, an integer ``x_int`` in ``base..base+K-1``.

    Attributes: as :class:`RecommenderEncoding` (without a recommender); ``continuous`` is the
    continuous part and ``space`` (derived) adds ``x_int``.
    """

    name: str
    continuous: Space
    n_combinations: int
    fn: BatchFn
    constrained: bool = True
    base: int = 1
    space: Space = dataclasses.field(init=False)

    def __post_init__(self):
        object.__setattr__(self, "space", _joint_space(self.continuous, self.n_combinations, self.base))

    def initial(self, n: int, seed: int, sampler: str) -> tuple[np.ndarray, np.ndarray]:
        full = initial_population(self.space, n, seed, sampler)
        return full, full[:, -1].astype(np.int64)

    def evaluate(self, x, labels, rng, iteration) -> Evaluation:
        combos = _check_combos(np.round(x[:, -1]), self.n_combinations, self.base, x.shape[0])
        f, v = self.fn(x[:, :-1], combos)
        return Evaluation(np.asarray(f, dtype=float), np.asarray(v, dtype=float), combos)


# ---------------------------------------------------------------------------
# the tether-net study
# ---------------------------------------------------------------------------
def tethernet_space() -> Space:
    """The 17 continuous variables of SPEC section 6 as a search space."""
    return Space(tuple(Real(v.name, v.lower, v.upper) for v in variables.CONTINUOUS))


def designs_of(x: np.ndarray, combos: np.ndarray) -> list[Design]:
    """Designs from (P, 17) continuous vectors and (P,) combination indices 1..180 (validated by Design)."""
    x = np.asarray(x, dtype=float)
    if x.ndim != 2 or x.shape[1] != variables.N_CONTINUOUS:
        raise DesignError("x", f"wrong shape {x.shape}", f"(P, {variables.N_CONTINUOUS})")
    return [Design(tuple(row), int(c)) for row, c in zip(x, np.asarray(combos), strict=True)]


def evaluator_fn(evaluator: Evaluator) -> BatchFn:
    """Wrap a Design evaluator as a batched (X, combos) -> (f, v) function (one evaluator call per batch)."""

    def fn(x: np.ndarray, combos: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        designs = designs_of(x, combos)
        f, v = evaluator(designs)
        f, v = np.asarray(f, dtype=float), np.asarray(v, dtype=float)
        if f.shape != (len(designs),) or v.shape != (len(designs),):
            raise DesignError("evaluator", f"returned shapes {f.shape}, {v.shape}", f"({len(designs)},) each")
        return f, v

    return fn


def tethernet_recommender_encoding(
    evaluator: Evaluator, recommender: Recommender | None = None, *, name: str = "tethernet_gnn"
) -> RecommenderEncoding:
    """Encoding (a) for the tether-net study (17 continuous variables, cached combination 1..180)."""
    return RecommenderEncoding(
        name, tethernet_space(), catalogue.N_COMBINATIONS, evaluator_fn(evaluator),
        KeepRecommender() if recommender is None else recommender, True, 1,
    )


def tethernet_integer_encoding(evaluator: Evaluator, *, name: str = "tethernet_int") -> IntegerEncoding:
    """Encoding (b) for the tether-net study: 18 variables, ``x_int`` in 1..180."""
    return IntegerEncoding(name, tethernet_space(), catalogue.N_COMBINATIONS, evaluator_fn(evaluator), True, 1)


def normalized_catalogue_features() -> np.ndarray:
    """(180, 7) node features of the catalogue normalised to [0, 1]; row i = combination i + 1."""
    return catalogue.normalize_features(catalogue.feature_matrix())


@dataclasses.dataclass(frozen=True)
class AnalyticEvaluator:
    """An analytic stand-in for the simulator-backed evaluator.

    With u the continuous vector normalised to [0, 1] and z the combination's
    normalised features:

        f = sum_j (u_j - c_j)^2 + w . z,     v = max(0, v_min - u_12)

    (u_12 is the normalised MU dry mass), so the optimum is u = c with the
    combination minimising w . z, feasible when c_12 >= v_min.

    Attributes:
        centre: (17,) c in [0, 1].
        weights: (7,) w.
        v_min: feasibility threshold on u_12.
    """

    centre: tuple[float, ...] = tuple(0.2 + 0.6 * ((7 * j) % 17) / 16 for j in range(17))
    weights: tuple[float, ...] = (0.3, -0.2, 0.5, 0.1, 0.2, -0.15, 0.25)
    v_min: float = 0.1

    def __call__(self, designs: Sequence[Design]) -> tuple[np.ndarray, np.ndarray]:
        x = np.array([d.vector for d in designs]).reshape(-1, variables.N_CONTINUOUS)
        combos = np.array([d.combination for d in designs], dtype=np.int64)
        u = variables.normalize(x)
        z = normalized_catalogue_features()[combos - 1]
        f = np.sum((u - np.asarray(self.centre)) ** 2, axis=1) + z @ np.asarray(self.weights)
        v = np.maximum(0.0, self.v_min - u[:, 12])
        return f, v

    def combination_scores(self) -> np.ndarray:
        """(180,) the combination term w . z of every combination."""
        return normalized_catalogue_features() @ np.asarray(self.weights)

    @property
    def optimum(self) -> tuple[float, int]:
        """(f*, best combination index)."""
        s = self.combination_scores()
        return float(s.min()), int(np.argmin(s)) + 1
