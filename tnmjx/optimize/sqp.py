"""SQP refinement of the continuous variables with the combination frozen (SPEC section 9).

scipy's SLSQP minimises the objective over the continuous variables inside
their bounds, in coordinates normalised to [0, 1] (the variables span five
orders of magnitude).  Gradients are forward differences computed by one
batched call with n perturbed vectors (a backward step where the forward one
would leave the box).  The result says whether the refined point beats the
start under the optimizer's feasibility-first comparison; if it does not, the
start is returned as the best.

A simulated capture is not smooth at small scales: a change of a design in its
last digits changes the contact sequence of net and debris, and the fuel with
it, by about 1e-5 kg at the paper's fidelity, whatever the size of the change
below about 1e-3 of a variable's range.  A forward difference at such a step
measures that roughness, not the slope.  :func:`noise_scan` measures it at the
start (the objective along random directions at a ladder of steps), gives the
noise floor and picks the smallest step whose change stands clear of it, for
:func:`refine` to use; it is written here (scipy's finite differences take a
fixed step and estimate no noise).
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


def _checked(x0, lower, upper) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(lower, upper, x0) as float arrays; a start of the wrong shape or outside the bounds is refused."""
    lower, upper = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != lower.shape:
        raise DesignError("x0", f"wrong shape {x0.shape}", f"{lower.shape}")
    if np.any(x0 < lower) or np.any(x0 > upper):
        raise DesignError("x0", "start outside the bounds", "lower <= x0 <= upper")
    return lower, upper, x0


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
    lower, upper, x0 = _checked(x0, lower, upper)
    n = lower.size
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

    res = refine(_frozen(evaluator, design.combination), design.vector, variables.LOWER, variables.UPPER, **options)
    return DesignRefineResult(design, Design(tuple(res.x), design.combination), res)


def _frozen(evaluator: Evaluator, combo: int) -> VectorFn:
    """The evaluator as a batched function of the 17 continuous variables, combination ``combo`` frozen."""

    def fn(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return evaluator(designs_of(x, np.full(x.shape[0], combo)))

    return fn


#: Steps of :func:`noise_scan`, in normalised coordinates: from steps whose change of the objective can
#: only be noise (up to 1e-4: at the paper's optima the slope is below about 1e-2 kg a range, so 1e-6 kg at most
#: there, against a noise floor of a few 1e-6 kg) to a tenth of the range.
SCAN_STEPS = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1)


@dataclasses.dataclass(frozen=True)
class NoiseScan:
    """Outcome of :func:`noise_scan`.

    Attributes:
        steps: (S,) the steps, normalised coordinates, ascending.
        f0: the objective at the start.
        f: (D, S) the objective along each of the D directions at each step.
        points: (D, S, n) the points evaluated there.
        small: steps up to this one sample the noise only.
        sigma: the noise floor: standard deviation of the objective at the small steps (0 where they agree;
            the slope's change across them counts too, so this bounds the noise from above).
        bias: their mean less ``f0``: how far the start lies below its neighbours (an optimum chosen among
            many noisy evaluations lies low).
        change: (S,) per step, the median over the directions of abs(f - the small steps' mean).
        snr: the change a step must reach, in noise floors.
        step: the smallest step above ``small`` whose change reaches ``snr * sigma`` (the largest step where none
            does: ``noise_dominated``).
        n_evals: evaluations used.
    """

    steps: np.ndarray
    f0: float
    f: np.ndarray
    points: np.ndarray
    small: float
    sigma: float
    bias: float
    change: np.ndarray
    snr: float
    step: float
    noise_dominated: bool
    n_evals: int

    def to_dict(self) -> dict:
        """JSON-ready."""
        return {"steps": self.steps.tolist(), "f0": self.f0, "f": self.f.tolist(), "points": self.points.tolist(),
                "small": self.small,
                "sigma": self.sigma, "bias": self.bias, "change": self.change.tolist(), "snr": self.snr,
                "step": self.step, "noise_dominated": self.noise_dominated, "n_evals": self.n_evals}


def noise_scan(
    fn: VectorFn,
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    f0: float | None = None,
    steps: tuple[float, ...] = SCAN_STEPS,
    n_dirs: int = 2,
    small: float = 1e-4,
    snr: float = 10.0,
    seed: int = 0,
) -> NoiseScan:
    """The objective of ``fn`` from ``x0`` along ``n_dirs`` random unit directions (normalised
    coordinates, pointing into the box at a coordinate on its bound, clipped to it) at each of ``steps``,
    in one batched call, and the forward-difference step it supports (see :class:`NoiseScan`).

    Args:
        fn: batched X (B, n) -> (f, v).
        x0: (n,) start, inside the bounds.
        f0: the objective at ``x0`` where known (else evaluated too).
        steps: the ladder; at least two samples (directions x steps) at or below ``small``, and a step above it.
        small: the largest step that samples the noise only.
        snr: the change a chosen step must reach, in noise floors.
        seed: of the directions.
    """
    lower, upper, x0 = _checked(x0, lower, upper)
    n = lower.size
    steps_a = np.asarray(sorted(steps), dtype=float)
    if not np.all((steps_a > 0) & (steps_a <= 1)):
        raise DesignError("steps", f"{steps} not all in (0, 1]", "normalised steps in (0, 1]")
    n_small = int(np.sum(steps_a <= small))
    if n_dirs < 1 or n_dirs * n_small < 2 or n_small == len(steps_a):
        raise DesignError("steps", f"{n_dirs} direction(s) x {n_small} step(s) <= {small:g} of {len(steps_a)}",
                          f"at least two samples at steps <= {small:g} and a step above it")
    span = upper - lower
    u0 = (x0 - lower) / span
    d = np.random.default_rng(seed).standard_normal((n_dirs, n))
    d = np.where(u0 >= 1.0, -np.abs(d), np.where(u0 <= 0.0, np.abs(d), d))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    u = np.clip(u0 + steps_a[None, :, None] * d[:, None, :], 0.0, 1.0).reshape(-1, n)
    points = np.clip(lower + u * span, lower, upper)
    x = points if f0 is not None else np.vstack([x0, points])
    f, _ = fn(x)
    f = np.asarray(f, dtype=float)
    if f0 is None:
        f0, f = float(f[0]), f[1:]
    f = f.reshape(n_dirs, len(steps_a))
    noise = f[:, :n_small].ravel()
    if not np.all(np.isfinite(noise)):
        raise DesignError("noise_scan", "the objective is not finite next to the start", "a finite objective")
    mean, sigma = float(noise.mean()), float(noise.std(ddof=1))
    change = np.median(np.abs(f - mean), axis=0)
    above = [k for k in range(n_small, len(steps_a)) if np.isfinite(change[k]) and change[k] > snr * sigma]
    k = above[0] if above else len(steps_a) - 1
    return NoiseScan(steps_a, float(f0), f, points.reshape(n_dirs, len(steps_a), n), float(small), sigma,
                     mean - float(f0), change, float(snr), float(steps_a[k]), not above, int(x.shape[0]))


def scan_design(evaluator: Evaluator, design: Design, **options) -> NoiseScan:
    """:func:`noise_scan` of a tether-net design's 17 continuous variables with its combination frozen."""
    from tnmjx.design import variables

    return noise_scan(_frozen(evaluator, design.combination), np.asarray(design.vector, dtype=float),
                      variables.LOWER, variables.UPPER, **options)
