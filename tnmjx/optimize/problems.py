"""Optimization problems: the interface the driver consumes and analytic test problems.

A problem is anything with a ``space``, a ``constrained`` flag, an
``initial(n, seed, sampler)`` population and a batched
``evaluate(x, labels, rng, iteration) -> Evaluation``.  The analytic problems
here have known optima and are the test bed of the optimizers:

* :func:`mixed_sphere` -- 5 continuous, 2 integer, 1 set-valued and 1 categorical variable;
* :func:`mixed_rosenbrock` -- shifted 4-D Rosenbrock with an integer and a categorical variable;
* :func:`psig20_problem` -- MINLPLib's cvxnonsep_psig20 restricted to the 101 valid
  integer combinations of the GNN-ReCo benchmark (data loaded by :func:`load_psig20`),
  with its true optimum from :func:`psig20_optimum` (exhaustive search over the 101
  combinations, a bounded convex solve each).
"""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Callable
from pathlib import Path
from typing import Protocol, runtime_checkable

import numpy as np
from scipy import optimize as sopt

from tnmjx.errors import DesignError
from tnmjx.optimize.mdpso import initial_population
from tnmjx.optimize.space import Choice, Discrete, Integer, Real, Space


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """Batched evaluation results.

    Attributes:
        f: (P,) objectives (NaN allowed: the optimizer counts it as +inf).
        v: (P,) total constraint violations >= 0, 0 = feasible.
        labels: (P,) int per-particle labels to carry (e.g. the combination used), or None.
    """

    f: np.ndarray
    v: np.ndarray
    labels: np.ndarray | None = None


@runtime_checkable
class Problem(Protocol):
    """What :func:`tnmjx.optimize.minimize` consumes."""

    name: str
    space: Space
    constrained: bool

    def initial(self, n: int, seed: int, sampler: str) -> tuple[np.ndarray, np.ndarray | None]:
        """Initial population (n, N_v) and optional (n,) int labels."""
        ...

    def evaluate(self, x: np.ndarray, labels: np.ndarray, rng: np.random.Generator, iteration: int) -> Evaluation:
        """Evaluate a population x (P, N_v) at 1-based ``iteration``; labels (P,) are the carried ones."""
        ...


@dataclasses.dataclass(frozen=True)
class AnalyticProblem:
    """A problem given by a batched function.

    Attributes:
        name: short name.
        space: the search space.
        fn: x (P, N_v) -> f (P,) or (f, v).
        constrained: whether ``fn`` returns violations.
        f_star: the known optimum value, or None.
        x_star: a known optimal point (N_v,), or None.
    """

    name: str
    space: Space
    fn: Callable[[np.ndarray], np.ndarray | tuple[np.ndarray, np.ndarray]]
    constrained: bool = False
    f_star: float | None = None
    x_star: tuple[float, ...] | None = None

    def initial(self, n: int, seed: int, sampler: str) -> tuple[np.ndarray, None]:
        return initial_population(self.space, n, seed, sampler), None

    def __call__(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(f, v) of a population (P, N_v); v is zeros for an unconstrained problem."""
        x = np.atleast_2d(np.asarray(x, dtype=float))
        out = self.fn(x)
        if self.constrained:
            f, v = out
        else:
            f, v = out, np.zeros(x.shape[0])
        return np.asarray(f, dtype=float), np.asarray(v, dtype=float)

    def evaluate(self, x, labels, rng, iteration) -> Evaluation:
        f, v = self(x)
        return Evaluation(f, v, None)


# ---------------------------------------------------------------------------
# mixed sphere and Rosenbrock
# ---------------------------------------------------------------------------
_SPHERE_OFFSETS = np.array([0.8, 0.0, 0.4, 1.5])
_SPHERE_CENTRES = np.array(
    [
        [1.0, -1.5, 0.5, 2.0, 0.0],
        [1.5, -1.0, 0.0, 2.5, -0.5],
        [0.5, -2.0, 1.0, 2.0, 0.5],
        [2.0, -1.0, -0.5, 3.0, -1.0],
    ]
)
_SPHERE_SET = (0.5, 1.3, 2.0, 3.7, 6.1)


def mixed_sphere() -> AnalyticProblem:
    """A mixed-discrete sphere with a categorical choice; optimum 0.

    Variables: x_1..x_5 in [-5, 5]; k_1, k_2 integers in -4..4; d in
    {0.5, 1.3, 2.0, 3.7, 6.1}; c in {"a", "b", "c", "d"}.

        f = sum_i (x_i - s_c,i)^2 + (k_1 - 2)^2 + (k_2 + 1)^2 + (d - 2)^2 + o_c

    with offsets o = (0.8, 0.0, 0.4, 1.5) and a centre s_c per choice that
    differs from the best one's by up to 1 per coordinate, so the choice
    interacts with x and each wrong choice is a local optimum.  f* = 0 at c = "b".
    """
    space = Space(
        (
            *(Real(f"x{i}", -5.0, 5.0) for i in range(1, 6)),
            Integer("k1", -4, 4),
            Integer("k2", -4, 4),
            Discrete("d", _SPHERE_SET),
            Choice("c", ("a", "b", "c", "d")),
        )
    )

    def fn(x: np.ndarray) -> np.ndarray:
        c = np.round(x[:, 8]).astype(int)
        cont = np.sum((x[:, :5] - _SPHERE_CENTRES[c]) ** 2, axis=1)
        return cont + (x[:, 5] - 2) ** 2 + (x[:, 6] + 1) ** 2 + (x[:, 7] - 2.0) ** 2 + _SPHERE_OFFSETS[c]

    x_star = (*_SPHERE_CENTRES[1], 2.0, -1.0, 2.0, 1.0)
    return AnalyticProblem("mixed_sphere", space, fn, False, 0.0, tuple(float(v) for v in x_star))


_ROSEN_OFFSETS = np.array([0.4, 0.0, 0.9])
_ROSEN_SHIFTS = np.array([[0.0, 0.5, 0.5, -0.5], [0.5, 0.0, 1.0, 0.0], [0.5, 0.5, 0.5, 0.5]])


def mixed_rosenbrock() -> AnalyticProblem:
    """A shifted 4-D Rosenbrock with an integer and a categorical choice; optimum 0.

    Variables: x_1..x_4 in [-2, 2]; k integer in 0..6; c in {"a", "b", "c"}.

        z = x - s_c + 1,   f = sum_{i<4} [100 (z_{i+1} - z_i^2)^2 + (1 - z_i)^2] + (k - 3)^2 + o_c

    with offsets o = (0.4, 0.0, 0.9) and shifts s_c within 1 of each other;
    f* = 0 at c = "b", x = s_b, k = 3.
    """
    space = Space((*(Real(f"x{i}", -2.0, 2.0) for i in range(1, 5)), Integer("k", 0, 6), Choice("c", ("a", "b", "c"))))

    def fn(x: np.ndarray) -> np.ndarray:
        c = np.round(x[:, 5]).astype(int)
        z = x[:, :4] - _ROSEN_SHIFTS[c] + 1.0
        ros = np.sum(100.0 * (z[:, 1:] - z[:, :-1] ** 2) ** 2 + (1.0 - z[:, :-1]) ** 2, axis=1)
        return ros + (x[:, 4] - 3) ** 2 + _ROSEN_OFFSETS[c]

    x_star = (*_ROSEN_SHIFTS[1], 3.0, 1.0)
    return AnalyticProblem("mixed_rosenbrock", space, fn, False, 0.0, tuple(float(v) for v in x_star))


def constrained_sphere() -> AnalyticProblem:
    """A small constrained mixed problem; optimum 1.0 on the constraint boundary.

    Variables: x_1, x_2 in [-3, 3]; k integer in -3..3.
    f = x_1^2 + x_2^2 + k^2 subject to g = 1 - x_1 - x_2 - k <= 0, violation v = max(g, 0).
    The unconstrained minimum (0) is infeasible; the optimum is x_1 = x_2 = 0.5, k = 0, f* = 0.5.
    """
    space = Space((Real("x1", -3.0, 3.0), Real("x2", -3.0, 3.0), Integer("k", -3, 3)))

    def fn(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        f = x[:, 0] ** 2 + x[:, 1] ** 2 + x[:, 2] ** 2
        g = 1.0 - x[:, 0] - x[:, 1] - x[:, 2]
        return f, np.maximum(g, 0.0)

    return AnalyticProblem("constrained_sphere", space, fn, True, 0.5, (0.5, 0.5, 0.0))


# ---------------------------------------------------------------------------
# cvxnonsep_psig20 over the 101 GNN-ReCo combinations
# ---------------------------------------------------------------------------
PSIG20_FILE = "psig20_combinations_101.csv"
PSIG20_A = np.array([0.32, 0.19, 0.405, 0.265, 0.175, 0.44, 0.275, 0.47, 0.31, 0.295])
PSIG20_B = np.array([0.105, 0.15, 0.235, 0.115, 0.42, 0.095, 0.115, 0.085, 0.115, 0.22])
PSIG20_X_LOWER, PSIG20_X_UPPER = 1.0, 10.0


@dataclasses.dataclass(frozen=True)
class Psig20Data:
    """The valid integer combinations of the psig20 benchmark.

    Attributes:
        z: (101, 10) float, row k = combination index k (0-based, as in the CSV).
        path: the file read.
    """

    z: np.ndarray
    path: str

    def __post_init__(self):
        z = np.array(self.z, dtype=float)
        z.flags.writeable = False
        object.__setattr__(self, "z", z)

    @property
    def n(self) -> int:
        return self.z.shape[0]


def load_psig20(data_dir: str | Path) -> Psig20Data:
    """Read ``psig20_combinations_101.csv`` from ``data_dir`` (or the file itself).

    Raises:
        DesignError: the file is missing or malformed.
    """
    path = Path(data_dir)
    if path.is_dir() or not path.suffix:
        path = path / PSIG20_FILE
    if not path.is_file():
        raise DesignError(
            "psig20_data", f"file not found: {path}", f"a directory holding {PSIG20_FILE} (e.g. ../shared/data)"
        )
    with path.open(newline="") as fh:
        rows = list(csv.reader(fh))
    header, body = rows[0], [r for r in rows[1:] if r]
    want = ["combination index"] + [f"z{i}" for i in range(1, 11)]
    if [h.strip() for h in header] != want:
        raise DesignError("psig20_data", f"unexpected header {header}", ", ".join(want))
    idx = np.array([int(r[0]) for r in body])
    if not np.array_equal(idx, np.arange(len(body))):
        raise DesignError("psig20_data", "combination index is not 0..n-1 in order")
    z = np.array([[float(v) for v in r[1:]] for r in body])
    if np.any(z < 1) or np.any(z > 10) or np.any(z != np.round(z)):
        raise DesignError("psig20_data", "z values must be integers 1..10")
    return Psig20Data(z, str(path))


def psig20_objective(z: np.ndarray, x: np.ndarray) -> np.ndarray:
    """f(Z, X) = 20000 prod z_i^-a_i prod x_i^-b_i + sum z_i + sum x_i.

    Shapes: z (P, 10), x (P, 10) -> (P,).
    """
    z = np.atleast_2d(z)
    x = np.atleast_2d(x)
    prod = np.exp(-(np.log(z) @ PSIG20_A) - (np.log(x) @ PSIG20_B))
    return 20000.0 * prod + z.sum(axis=1) + x.sum(axis=1)


def psig20_problem(data: Psig20Data) -> AnalyticProblem:
    """The psig20 benchmark as a mixed problem: x_1..x_10 in [1, 10] and a categorical combination.

    The combination is one :class:`~tnmjx.optimize.space.Choice` over the
    101 rows in the CSV order (option k = combination index k).  The known
    optimum comes from :func:`psig20_optimum`.
    """
    reals = tuple(Real(f"x{i}", PSIG20_X_LOWER, PSIG20_X_UPPER) for i in range(1, 11))
    space = Space((*reals, Choice("combination", tuple(range(data.n)))))
    z_all = data.z

    def fn(x: np.ndarray) -> np.ndarray:
        return psig20_objective(z_all[np.round(x[:, 10]).astype(int)], x[:, :10])

    f_star, k_star, x_star = psig20_optimum(data)
    return AnalyticProblem("psig20", space, fn, False, f_star, (*x_star, float(k_star)))


def psig20_solve_combination(z: np.ndarray) -> tuple[float, np.ndarray]:
    """Minimise psig20 over x in [1, 10]^10 for one fixed combination z (10,).

    For fixed z the objective C prod x^-b + sum x is convex on the box, so a
    bounded quasi-Newton solve from two starts finds its minimum.

    Returns:
        (f_min, x_min (10,)).
    """
    c = 20000.0 * np.exp(-np.log(z) @ PSIG20_A)
    s = z.sum()

    def fun(x):
        p = c * np.exp(-np.log(x) @ PSIG20_B)
        return p + s + x.sum(), 1.0 - PSIG20_B * p / x

    best = None
    for x0 in (np.full(10, 3.0), np.full(10, 8.0)):
        res = sopt.minimize(
            fun, x0, jac=True, method="L-BFGS-B", bounds=[(PSIG20_X_LOWER, PSIG20_X_UPPER)] * 10,
            options={"ftol": 1e-15, "gtol": 1e-12, "maxiter": 2000},
        )
        if best is None or res.fun < best.fun:
            best = res
    return float(best.fun), np.asarray(best.x)


def psig20_optimum(data: Psig20Data) -> tuple[float, int, np.ndarray]:
    """True optimum by exhaustive search: (f*, combination index k*, x* (10,))."""
    sols = [psig20_solve_combination(z) for z in data.z]
    k = int(np.argmin([s[0] for s in sols]))
    return sols[k][0], k, sols[k][1]


def psig20_combination_optima(data: Psig20Data) -> np.ndarray:
    """Per-combination optimum values, (101,)."""
    return np.array([psig20_solve_combination(z)[0] for z in data.z])


PROBLEMS: dict[str, Callable[[], AnalyticProblem]] = {
    "mixed_sphere": mixed_sphere,
    "mixed_rosenbrock": mixed_rosenbrock,
    "constrained_sphere": constrained_sphere,
}
