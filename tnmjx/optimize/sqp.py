"""SQP refinement of the continuous variables with the combination frozen (SPEC section 9).

scipy's SLSQP minimises the objective over the continuous variables inside
their bounds, in coordinates normalised to [0, 1] (the variables span five
orders of magnitude).  Gradients are forward differences computed by one
batched call with n perturbed vectors (a backward step where the forward one
would leave the box).  The result says whether the refined point beats the
start under the optimizer's feasibility-first comparison; if it does not, the
start is returned as the best.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np
from scipy import optimize as sopt

from tnmjx.design import Design
from tnmjx.errors import DesignError
from tnmjx.optimize.encodings import Evaluator, designs_of

#: X (B, n) -> (f (B,), v (B,)).
VectorFn = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclasses.dataclass(frozen=True)
class RefineResult:
    """Outcome of :func:`refine`.

    Attributes:
        x0, x: (n,) start and best point (``x`` is ``x0`` unless improved).
        f0, f: objectives at them; v0, v: violations at them.
        improved: the refined point is strictly better (feasibility-first).
        n_evals: evaluations used; n_calls: batched calls made.
        nit: SLSQP iterations; message: SLSQP's message.
    """

    x0: np.ndarray
    x: np.ndarray
    f0: float
    f: float
    v0: float
    v: float
    improved: bool
    n_evals: int
    n_calls: int
    nit: int
    message: str


def refine(
    fn: VectorFn,
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    step: float = 1e-7,
    maxiter: int = 100,
    ftol: float = 1e-12,
) -> RefineResult:
    """Refine ``x0`` by SLSQP on ``fn``'s objective inside [lower, upper].

    Args:
        fn: batched X (B, n) -> (f, v).
        x0: (n,) start, inside the bounds.
        lower, upper: (n,) bounds.
        step: forward-difference step in normalised coordinates.
        maxiter, ftol: SLSQP options.
    """
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    n = lower.size
    if x0.shape != (n,):
        raise DesignError("x0", f"wrong shape {x0.shape}", f"({n},)")
    if np.any(x0 < lower) or np.any(x0 > upper):
        raise DesignError("x0", "start outside the bounds", "lower <= x0 <= upper")
    span = upper - lower
    cache: dict[bytes, tuple[float, float]] = {}
    counts = {"evals": 0, "calls": 0}

    # the start is evaluated at x0 itself: lower + ((x0 - lower) / span) * span may differ from x0 in
    # the last bit, which is another design (another store key, and another outcome, the capture being
    # sensitive to its initial state)
    exact: dict[bytes, np.ndarray] = {}

    def to_x(u: np.ndarray) -> np.ndarray:
        x = exact.get(u.tobytes())
        return x.copy() if x is not None else np.clip(lower + np.clip(u, 0.0, 1.0) * span, lower, upper)

    def run(us: list[np.ndarray]) -> None:
        todo = [u for u in us if u.tobytes() not in cache]
        if not todo:
            return
        f, v = fn(np.stack([to_x(u) for u in todo]))
        counts["evals"] += len(todo)
        counts["calls"] += 1
        for u, fi, vi in zip(todo, np.asarray(f, dtype=float), np.asarray(v, dtype=float), strict=True):
            cache[u.tobytes()] = (fi, vi)

    def fun(u: np.ndarray) -> float:
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        run([u])
        return cache[u.tobytes()][0]

    def jac(u: np.ndarray) -> np.ndarray:
        u = np.clip(np.asarray(u, dtype=float), 0.0, 1.0)
        h = np.where(u + step <= 1.0, step, -step)
        pert = [u + h[j] * np.eye(n)[j] for j in range(n)]
        run([u])
        run(pert)  # one batched call with the n perturbed points
        f0 = cache[u.tobytes()][0]
        return np.array([(cache[p.tobytes()][0] - f0) / h[j] for j, p in enumerate(pert)])

    u0 = (x0 - lower) / span
    exact[u0.tobytes()] = x0.copy()
    run([u0])
    f0, v0 = cache[u0.tobytes()]
    f0c, v0c = (np.inf if np.isnan(f0) else f0), (np.inf if np.isnan(v0) else v0)
    if not np.isfinite(f0c):
        return RefineResult(x0, x0, f0, f0, v0, v0, False, counts["evals"], counts["calls"], 0, "start is not finite")
    res = sopt.minimize(
        fun, u0, jac=jac, method="SLSQP", bounds=[(0.0, 1.0)] * n, options={"maxiter": maxiter, "ftol": ftol}
    )
    u1 = np.clip(res.x, 0.0, 1.0)
    run([u1])
    f1, v1 = cache[u1.tobytes()]
    f1c, v1c = (np.inf if np.isnan(f1) else f1), (np.inf if np.isnan(v1) else v1)
    improved = bool((v1c < v0c) or (v1c == v0c and f1c < f0c))
    x_best, f_best, v_best = (to_x(u1), f1, v1) if improved else (x0, f0, v0)
    return RefineResult(
        x0, x_best, float(f0), float(f_best), float(v0), float(v_best), improved,
        counts["evals"], counts["calls"], int(res.nit), str(res.message),
    )


@dataclasses.dataclass(frozen=True)
class DesignRefineResult:
    """Outcome of :func:`refine_design`: the start and best designs plus the :class:`RefineResult`."""

    design0: Design
    design: Design
    result: RefineResult

    @property
    def improved(self) -> bool:
        return self.result.improved

    @property
    def f0(self) -> float:
        return self.result.f0

    @property
    def f(self) -> float:
        return self.result.f


def refine_design(evaluator: Evaluator, design: Design, **options) -> DesignRefineResult:
    """SQP on a tether-net design's 17 continuous variables with its combination frozen.

    Each gradient is one batched evaluator call with 17 perturbed designs.
    ``options`` go to :func:`refine`.
    """
    from tnmjx.design import variables

    combo = design.combination

    def fn(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return evaluator(designs_of(x, np.full(x.shape[0], combo)))

    res = refine(fn, design.vector, variables.LOWER, variables.UPPER, **options)
    return DesignRefineResult(design, Design(tuple(res.x), combo), res)

