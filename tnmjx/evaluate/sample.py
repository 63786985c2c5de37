"""Design sweeps: N designs by Sobol, Latin hypercube, uniform random or a full grid.

A sweep varies some dimensions and fixes the rest at a base design's values.
The dimensions are the 17 continuous variables (sampled between their bounds)
and ``"combination"`` (drawn from a set of combination indices, all 180 by
default).  ``tnmjx sample`` writes the result as CSV
(:mod:`tnmjx.evaluate.csvio`); a batched sweep is ``sample`` then ``evaluate``.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence

import numpy as np

from tnmjx.design import Design, baseline, catalogue, variables
from tnmjx.errors import DesignError

SAMPLERS = ("sobol", "lhs", "random", "grid")
COMBINATION = "combination"


def _check_vary(vary) -> tuple[str, ...]:
    allowed = (*variables.NAMES, COMBINATION)
    if vary is None:
        return allowed
    vary = tuple(vary)
    if not vary:
        raise DesignError("vary", "no dimension to vary", ", ".join(allowed))
    for name in vary:
        if name not in allowed:
            raise DesignError("vary", f"unknown dimension {name!r}", ", ".join(allowed))
    if len(set(vary)) != len(vary):
        raise DesignError("vary", f"a dimension is named twice in {list(vary)}", "distinct names")
    return tuple(n for n in allowed if n in vary)  # canonical order


def _check_combinations(combinations) -> np.ndarray:
    if combinations is None:
        return np.arange(1, catalogue.N_COMBINATIONS + 1)
    arr = np.asarray(list(combinations))
    if arr.size == 0:
        raise DesignError("combinations", "empty set", f"integers 1..{catalogue.N_COMBINATIONS}")
    for c in arr.tolist():
        if isinstance(c, bool) or not isinstance(c, int) or not 1 <= c <= catalogue.N_COMBINATIONS:
            raise DesignError("combinations", f"unknown combination {c!r}", f"integers 1..{catalogue.N_COMBINATIONS}")
    return arr.astype(int)


def sample(
    n: int,
    *,
    method: str = "sobol",
    seed: int = 0,
    vary: Sequence[str] | None = None,
    base: Design | None = None,
    combinations: Sequence[int] | None = None,
    levels: int | None = None,
) -> list[Design]:
    """Sample designs.

    Args:
        n: number of designs (for ``"grid"``: an upper bound, see ``levels``).
        method: ``"sobol"`` (scrambled), ``"lhs"``, ``"random"`` (uniform) or ``"grid"``.
        seed: seed of ``numpy.random.default_rng`` for the scrambling or draws.
        vary: the dimensions to vary (variable names and/or ``"combination"``);
            None varies all 18.
        base: values of the fixed dimensions (default: the study's baseline
            design, whose L_ct of 2.414 m is kept with its bounds exemption
            unless L_ct is varied).
        combinations: the combination indices ``"combination"`` is drawn from (default all 180).
        levels: grid points per continuous variable, bounds included; by
            default the largest L >= 2 with L^d x (number of combinations) <= n,
            d the number of varied continuous variables.  A grid holds every
            point of the product, so it may hold fewer (or, at L = 2, more)
            than n designs.

    Returns:
        The designs, in sampling order.
    """
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise DesignError("n", f"value {n!r} must be a positive integer", "integers >= 1")
    if method not in SAMPLERS:
        raise DesignError("method", f"unknown sampler {method!r}", ", ".join(SAMPLERS))
    vary = _check_vary(vary)
    combos = _check_combinations(combinations)
    base = baseline() if base is None else base
    if not isinstance(base, Design):
        raise DesignError("base", f"expected a Design, got {type(base).__name__}")
    cont = [variables.INDEX[v] for v in vary if v != COMBINATION]
    vary_combo = COMBINATION in vary
    lo, hi = variables.LOWER[cont], variables.UPPER[cont]

    if method == "grid":
        k = len(combos) if vary_combo else 1
        d = len(cont)
        if levels is None:
            levels = 2
            while d and (levels + 1) ** d * k <= n:
                levels += 1
        if isinstance(levels, bool) or not isinstance(levels, int) or levels < 2:
            raise DesignError("levels", f"value {levels!r} must be an integer >= 2", "integers >= 2")
        axes = [np.linspace(a, b, levels) for a, b in zip(lo, hi, strict=True)]
        points = list(itertools.product(*axes)) if d else [()]
        chosen = combos if vary_combo else [base.combination]
        rows = [(np.array(p, dtype=float), int(c)) for c in chosen for p in points]
    else:
        dim = len(cont) + int(vary_combo)
        rng = np.random.default_rng(seed)
        if method == "sobol":
            from scipy.stats import qmc

            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # non-power-of-two n: balance is still fine for a sweep
                u = qmc.Sobol(dim, scramble=True, rng=rng).random(n)
        elif method == "lhs":
            from scipy.stats import qmc

            u = qmc.LatinHypercube(dim, rng=rng).random(n)
        else:
            u = rng.random((n, dim))
        xs = lo + u[:, : len(cont)] * (hi - lo)
        if vary_combo:
            idx = np.minimum((u[:, -1] * len(combos)).astype(int), len(combos) - 1)
            cs = combos[idx]
        else:
            cs = np.full(n, base.combination)
        rows = [(xs[i], int(cs[i])) for i in range(n)]

    exempt = frozenset(e for e in base.bounds_exempt if variables.INDEX[e] not in cont)
    designs = []
    for x_var, c in rows:
        x = np.array(base.x)
        x[cont] = np.clip(x_var, lo, hi)  # keeps round-off inside the bounds
        designs.append(Design(tuple(float(v) for v in x), c, exempt))
    return designs


def grid_size(levels: int, n_continuous: int, n_combinations: int = 1) -> int:
    """Number of designs of a grid: levels^n_continuous x n_combinations."""
    return int(math.prod([levels] * n_continuous) * n_combinations)
