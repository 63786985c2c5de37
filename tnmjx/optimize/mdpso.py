"""MDPSO: mixed-discrete particle swarm optimization with explicit diversity preservation.

Chowdhury, Tong, Messac, Zhang, "A mixed-discrete particle swarm optimization
algorithm with explicit diversity-preservation", Struct. Multidisc. Optim.
47:367-388 (2013), as SPEC section 9 describes it.  Written by hand from that
description because no maintained Python implementation of MDPSO exists (the
only public one is MATLAB, and its circulating copy never snaps set-valued
variables and counts the fractional-box population over the last particle
only; both are done right here).

The optimizer is an immutable strategy object with ``init / ask / tell`` over
an immutable :class:`MDPSOState`, hyper-parameters in a separate frozen
:class:`MDPSOParams` (evosax style)::

    opt = MDPSO(space, constrained=False)
    params = opt.default_params
    state = opt.init(seed, params)
    while opt.stop_reason(state, params) is None:
        x, state = opt.ask(state, params)          # (P, N_v)
        f, v = problem(x)                          # (P,), (P,)
        state = opt.tell(state, x, f, v, params)

One iteration, per particle i with three scalar uniform numbers r_l, r_g, r_d:

    v_i <- alpha v_i + beta_l r_l (p_i - x_i) + beta_g r_g (g - x_i) - gamma_c r_d (g - x_i)

(the last term every ``div_iter`` iterations); a component that would cross
a bound is shortened to land on it; each discrete coordinate is set to its
nearest feasible value, or with probability gamma_d,j to one of the two
feasible values bracketing it, chosen at random; a discrete component's
velocity is reset to the move actually made.  gamma_c and gamma_d,j come from
the population's measured diversity (:func:`diversity`).

Comparisons are feasibility-first on the total constraint violation v >= 0
(smaller v wins; equal v compares the objective; exact ties are broken at
random).  NaN objectives and violations count as +inf, so they never become a
best while any finite value exists.

All randomness comes from the state's own generator (its bit-generator state
is part of the state, so a checkpoint resumes exactly); the seed is explicit.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import warnings
from typing import Any

import numpy as np
from scipy.stats import qmc

from tnmjx.errors import DesignError
from tnmjx.optimize.space import Space

SAMPLERS = ("sobol", "lhs")


# ---------------------------------------------------------------------------
# hyper-parameters
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class MDPSOParams:
    """MDPSO hyper-parameters (defaults: the study's, unconstrained set of SPEC section 9).

    Attributes:
        pop_size: number of particles P (study: 100).
        max_iter: iteration budget, counting the initial population as iteration 1 (study: 200).
        inertia: alpha.
        cognitive: beta_l, pull toward the particle's own best.
        social: beta_g, pull toward the global best.
        gamma_c0: scale of the continuous diversity-preservation term.
        gamma_min: gamma_c / gamma_c0 at a population diversity D_c = 1 (sets sigma_c).
        lambda_h: side of the fractional box around the global best, as a share of the population's range.
        gamma_d0: largest probability of the stochastic discrete step.
        div_iter: apply the diversity term every ``div_iter`` iterations.
        stall_iters: stop after this many iterations without improvement (0 disables the rule).
        stall_tol: an improvement must exceed this (absolute, in f or in v).
        sampler: initial sample, ``"sobol"`` (scrambled) or ``"lhs"``.
    """

    pop_size: int = 100
    max_iter: int = 200
    inertia: float = 0.5
    cognitive: float = 1.4
    social: float = 1.4
    gamma_c0: float = 0.5
    gamma_min: float = 1e-10
    lambda_h: float = 0.25
    gamma_d0: float = 0.5
    div_iter: int = 1
    stall_iters: int = 15
    stall_tol: float = 1e-5
    sampler: str = "sobol"

    def __post_init__(self):
        def need(cond: bool, name: str, allowed: str):
            if not cond:
                raise DesignError(name, f"invalid value {getattr(self, name)!r}", allowed)

        for name in ("pop_size", "max_iter", "div_iter", "stall_iters"):
            value = getattr(self, name)
            need(isinstance(value, (int, np.integer)) and not isinstance(value, bool), name, "an integer")
        need(self.pop_size >= 2, "pop_size", "integer >= 2")
        need(self.max_iter >= 1, "max_iter", "integer >= 1")
        need(self.div_iter >= 1, "div_iter", "integer >= 1")
        need(self.stall_iters >= 0, "stall_iters", "integer >= 0 (0 disables)")
        for name in ("inertia", "cognitive", "social", "gamma_c0", "gamma_d0", "stall_tol"):
            value = getattr(self, name)
            need(isinstance(value, (int, float)) and math.isfinite(value) and value >= 0, name, "finite number >= 0")
        need(0.0 < self.gamma_min < 1.0, "gamma_min", "0 < gamma_min < 1")
        need(0.0 < self.lambda_h <= 1.0, "lambda_h", "0 < lambda_h <= 1")
        need(self.gamma_d0 <= 1.0, "gamma_d0", "[0, 1]")
        need(self.sampler in SAMPLERS, "sampler", ", ".join(SAMPLERS))

    @classmethod
    def unconstrained(cls, **changes) -> MDPSOParams:
        """SPEC defaults for unconstrained problems: gamma_c0 0.5, gamma_min 1e-10, lambda_h 0.25."""
        return cls(**{"gamma_c0": 0.5, "gamma_min": 1e-10, "lambda_h": 0.25, **changes})

    @classmethod
    def constrained(cls, **changes) -> MDPSOParams:
        """SPEC defaults for constrained problems: gamma_c0 2.0, gamma_min 1e-5, lambda_h 0.1."""
        return cls(**{"gamma_c0": 2.0, "gamma_min": 1e-5, "lambda_h": 0.1, **changes})

    def replace(self, **changes) -> MDPSOParams:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


# ---------------------------------------------------------------------------
# state
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class IterationRecord:
    """One row of the history, written by every :meth:`MDPSO.tell`.

    Attributes:
        iteration: 1-based iteration (1 = the initial population).
        best_f: objective of the global best.
        best_v: total constraint violation of the global best.
        diversity: the population's diversity measure D_c after the iteration.
        n_evals: cumulative number of evaluations.
        wall_s: cumulative wall time in seconds (not reproducible; excluded from comparisons).
    """

    iteration: int
    best_f: float
    best_v: float
    diversity: float
    n_evals: int
    wall_s: float

    def key(self) -> tuple:
        """The reproducible fields (everything but wall time)."""
        return (self.iteration, self.best_f, self.best_v, self.diversity, self.n_evals)


ARRAY_FIELDS = (
    "x", "vel", "f", "v", "labels", "pbest_x", "pbest_f", "pbest_v", "pbest_labels", "gbest_x", "gamma_d",
)


@dataclasses.dataclass(frozen=True)
class MDPSOState:
    """The full, immutable MDPSO state (arrays are read-only).

    Attributes:
        x: (P, N_v) current positions (the last population asked for).
        vel: (P, N_v) velocities.
        f, v: (P,) objective and violation of the last evaluated population (+inf before any).
        labels: (P,) int, an opaque per-particle tag carried with the particle
            (the tether-net encoding caches each particle's combination here).
        pbest_x, pbest_f, pbest_v, pbest_labels: personal bests, shapes as above.
        gbest_x: (N_v,) global best; gbest_f, gbest_v, gbest_label its values.
        gamma_c: current diversity-term coefficient.
        gamma_d: (N_d,) current stochastic-step probability per discrete variable.
        diversity: current D_c.
        iteration: number of completed tells.
        n_evals: cumulative evaluations.
        stall_ref_f, stall_ref_v, stall_count: bookkeeping of the stopping rules.
        seed: the run's seed.
        rng_state: JSON text of the generator's bit-generator state.
        history: one :class:`IterationRecord` per completed iteration.
        wall_s: cumulative wall time; t_last: perf_counter at the last tell (not checkpointed).
    """

    x: np.ndarray
    vel: np.ndarray
    f: np.ndarray
    v: np.ndarray
    labels: np.ndarray
    pbest_x: np.ndarray
    pbest_f: np.ndarray
    pbest_v: np.ndarray
    pbest_labels: np.ndarray
    gbest_x: np.ndarray
    gbest_f: float
    gbest_v: float
    gbest_label: int
    gamma_c: float
    gamma_d: np.ndarray
    diversity: float
    iteration: int
    n_evals: int
    stall_ref_f: float
    stall_ref_v: float
    stall_count: int
    seed: int
    rng_state: str
    history: tuple[IterationRecord, ...] = ()
    wall_s: float = 0.0
    t_last: float = dataclasses.field(default=0.0, compare=False)

    def __post_init__(self):
        for name in ARRAY_FIELDS:
            a = np.array(getattr(self, name))
            a.flags.writeable = False
            object.__setattr__(self, name, a)

    def replace(self, **changes) -> MDPSOState:
        return dataclasses.replace(self, **changes)

    @property
    def rng(self) -> np.random.Generator:
        """A fresh Generator positioned at this state's stream (drawing from it does not change the state)."""
        return _rng_from(self.rng_state)

    @property
    def best_feasible(self) -> bool:
        return self.gbest_v == 0.0


def _rng_from(text: str) -> np.random.Generator:
    data = json.loads(text)
    bg = getattr(np.random, data["bit_generator"])()
    bg.state = data
    return np.random.Generator(bg)


def _rng_text(rng: np.random.Generator) -> str:
    return json.dumps(rng.bit_generator.state)


# ---------------------------------------------------------------------------
# pieces of the algorithm
# ---------------------------------------------------------------------------
def initial_population(space: Space, n: int, seed: int, sampler: str = "sobol") -> np.ndarray:
    """A seeded quasi-random sample scaled to the box, discrete coordinates snapped.

    Args:
        space: the search space (N_v coordinates).
        n: number of particles.
        seed: integer seed; the sample depends on (seed, n, N_v, sampler) only.
        sampler: ``"sobol"`` (scrambled Sobol) or ``"lhs"`` (Latin hypercube).

    Returns:
        (n, N_v) positions inside the bounds with feasible discrete values.
    """
    if sampler not in SAMPLERS:
        raise DesignError("sampler", f"unknown sampler {sampler!r}", ", ".join(SAMPLERS))
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        raise DesignError("pop_size", f"invalid value {n!r}", "integer >= 1")
    rng = np.random.default_rng([int(seed), 0])
    engine = qmc.Sobol(space.n, scramble=True, rng=rng) if sampler == "sobol" else qmc.LatinHypercube(space.n, rng=rng)
    with warnings.catch_warnings():
        # Sobol's balance warning for n not a power of 2: the sample is still a valid low-discrepancy start.
        warnings.simplefilter("ignore", UserWarning)
        u = engine.random(int(n))
    x = space.lower + u * (space.upper - space.lower)
    return space.snap_nearest(x)


@dataclasses.dataclass(frozen=True)
class Diversity:
    """Diversity measures of a population (SPEC section 9).

    Attributes:
        H: hypercube ratio prod_j range_j / (ub_j - lb_j).
        n_frac: particles inside the lambda_h-fractional box around g.
        a: (lambda_h (P + 1) / (n_frac + 1))^(1 / N_v).
        D_c: a H^(1 / N_v).
        gamma_c: gamma_c0 exp(-D_c^2 / (2 sigma_c^2)), sigma_c = 1 / sqrt(2 ln(1 / gamma_min)).
        gamma_d: (N_d,) gamma_d0 exp(-D_j^2 / (2 sigma_j^2)), D_j = a range_j / (ub_j - lb_j),
            sigma_j = 1 / sqrt(2 ln n_j).
    """

    H: float
    n_frac: int
    a: float
    D_c: float
    gamma_c: float
    gamma_d: np.ndarray


def diversity(x: np.ndarray, g: np.ndarray, space: Space, params: MDPSOParams) -> Diversity:
    """Measure a population's diversity and derive gamma_c and gamma_d,j.

    Shapes: x (P, N_v), g (N_v,).  All N_v coordinates, discrete included,
    enter H, the fractional box and the exponent 1 / N_v.
    """
    p, n_v = x.shape
    span = space.upper - space.lower
    xmin, xmax = x.min(axis=0), x.max(axis=0)
    rng_ = xmax - xmin
    ratio = rng_ / span
    # prod of the N_v-th roots, not the N_v-th root of the product: no underflow in many dimensions.
    h_root = float(np.prod(ratio ** (1.0 / n_v)))
    side = params.lambda_h * rng_
    lo = np.clip(g - 0.5 * side, xmin, xmax - side)  # box centred on g, shifted into the population's box
    hi = lo + side
    tol = 1e-12 * span
    inside = np.all((x >= lo - tol) & (x <= hi + tol), axis=1)
    n_frac = int(inside.sum())
    a = (params.lambda_h * (p + 1) / (n_frac + 1)) ** (1.0 / n_v)
    d_c = a * h_root
    sigma_c = 1.0 / math.sqrt(2.0 * math.log(1.0 / params.gamma_min))
    gamma_c = params.gamma_c0 * math.exp(-(d_c**2) / (2.0 * sigma_c**2))
    dj = space.discrete_index
    nj = space.n_values
    d_j = a * ratio[dj]
    sigma_j = 1.0 / np.sqrt(2.0 * np.log(nj))
    gamma_d = params.gamma_d0 * np.exp(-(d_j**2) / (2.0 * sigma_j**2))
    return Diversity(h_root**n_v, n_frac, float(a), float(d_c), float(gamma_c), gamma_d)


@dataclasses.dataclass(frozen=True)
class Collapsed:
    """A continuous coordinate on which the whole swarm holds one value.

    Attributes:
        name: the variable's name; index: its coordinate index.
        value: the value every position, personal best and the global best hold.
        bound: ``"lower"`` or ``"upper"`` when that value is the bound, else ``None``.
        frozen: no later iteration can move it (see :func:`collapsed`).
    """

    name: str
    index: int
    value: float
    bound: str | None
    frozen: bool


def collapsed(state: MDPSOState, space: Space) -> tuple[Collapsed, ...]:
    """The continuous coordinates on which the swarm has collapsed to one value c.

    A coordinate j has collapsed when every particle's position, every
    personal best and the global best hold c.  Then p_i - x_i and g - x_i are
    zero in j, so the cognitive, social and diversity terms of the velocity
    update are zero there and only the inertia term alpha v_i is left.  The
    coordinate is *frozen* when, besides, every particle's velocity in j is
    zero or points out of the box from the bound c is on (the move is then
    shortened to nothing, and the velocity set to it): no particle moves in j
    again, so no later best differs in j and the run keeps c to its end.
    With a collapsed coordinate the hypercube ratio H, and so D_c, is 0:
    gamma_c is at gamma_c0, to no effect along that coordinate.  Discrete
    coordinates are left out: their stochastic update can still move them.
    """
    out = []
    for j in np.flatnonzero(~space.discrete):
        c = float(state.gbest_x[j])
        if not (np.all(state.x[:, j] == c) and np.all(state.pbest_x[:, j] == c)):
            continue
        vel = state.vel[:, j]
        bound = "lower" if c == space.lower[j] else "upper" if c == space.upper[j] else None
        outward = vel < 0 if bound == "lower" else vel > 0 if bound == "upper" else np.zeros_like(vel, dtype=bool)
        out.append(Collapsed(space.names[j], int(j), c, bound, bool(np.all((vel == 0) | outward))))
    return tuple(out)


def _clean(values, p: int, field: str) -> np.ndarray:
    try:
        arr = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DesignError(field, f"not numeric ({exc})", f"({p},) numbers") from None
    if arr.shape != (p,):
        raise DesignError(field, f"wrong shape {arr.shape}", f"({p},), one value per particle")
    return np.where(np.isnan(arr), np.inf, arr)


def better(f_new, v_new, f_old, v_old, u: np.ndarray) -> np.ndarray:
    """Feasibility-first comparison with random tie-breaks.

    The new solution wins when its violation is smaller, or violations are
    equal and its objective is smaller, or both are equal and ``u < 0.5``.

    Shapes: all arguments (P,) (or broadcastable); u uniform in [0, 1).  NaN
    must already be mapped to +inf.
    """
    return (v_new < v_old) | ((v_new == v_old) & ((f_new < f_old) | ((f_new == f_old) & (u < 0.5))))


def argbest(f: np.ndarray, v: np.ndarray, rng: np.random.Generator) -> int:
    """Index of the best of (f, v) pairs, feasibility-first, exact ties at random (one draw)."""
    vmin = v.min()
    cand = np.flatnonzero(v == vmin)
    fmin = f[cand].min()
    cand = cand[f[cand] == fmin]
    return int(cand[rng.integers(len(cand))])


# ---------------------------------------------------------------------------
# the strategy
# ---------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class MDPSO:
    """MDPSO over a mixed :class:`~tnmjx.optimize.space.Space`.

    Attributes:
        space: the search space.
        constrained: whether the problem has constraints; picks the default parameter set.
    """

    space: Space
    constrained: bool = False

    @property
    def default_params(self) -> MDPSOParams:
        return MDPSOParams.constrained() if self.constrained else MDPSOParams.unconstrained()

    # -- init -------------------------------------------------------------------
    def init(
        self,
        seed: int,
        params: MDPSOParams,
        *,
        x0: np.ndarray | None = None,
        labels: np.ndarray | None = None,
    ) -> MDPSOState:
        """A fresh state: initial population (seeded qmc sample unless ``x0``), zero velocities.

        Args:
            seed: integer seed of the whole run.
            params: hyper-parameters.
            x0: optional (P, N_v) initial population (bounds and discrete feasibility are checked).
            labels: optional (P,) int initial per-particle labels (default 0).
        """
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise DesignError("seed", f"invalid seed {seed!r}", "integer >= 0")
        p, n_v = params.pop_size, self.space.n
        if x0 is None:
            x0 = initial_population(self.space, p, int(seed), params.sampler)
        x0 = self.space.validate(x0, field="x0")
        if x0.shape != (p, n_v):
            raise DesignError("x0", f"wrong shape {x0.shape}", f"({p}, {n_v}) for pop_size {p}")
        lab = np.zeros(p, dtype=np.int64) if labels is None else _labels(labels, p)
        inf = np.full(p, np.inf)
        rng = np.random.default_rng([int(seed), 1])
        nd = len(self.space.discrete_index)
        return MDPSOState(
            x=x0, vel=np.zeros((p, n_v)), f=inf, v=inf, labels=lab,
            pbest_x=x0, pbest_f=inf, pbest_v=inf, pbest_labels=lab,
            gbest_x=x0[0], gbest_f=math.inf, gbest_v=math.inf, gbest_label=int(lab[0]),
            gamma_c=params.gamma_c0, gamma_d=np.full(nd, params.gamma_d0), diversity=math.nan,
            iteration=0, n_evals=0, stall_ref_f=math.inf, stall_ref_v=math.inf, stall_count=0,
            seed=int(seed), rng_state=_rng_text(rng), history=(), wall_s=0.0, t_last=time.perf_counter(),
        )

    # -- ask --------------------------------------------------------------------
    def ask(self, state: MDPSOState, params: MDPSOParams) -> tuple[np.ndarray, MDPSOState]:
        """The next population to evaluate.

        At iteration 0 this is the initial population; afterwards every particle
        moves once (velocity update, bound shortening, discrete update).

        Returns:
            x: (P, N_v) positions inside the bounds, discrete values feasible.
            state: the state holding the moved particles.
        """
        if state.iteration == 0:
            return np.array(state.x), state
        sp = self.space
        rng = state.rng
        p = state.x.shape[0]
        x = state.x
        r = rng.random((p, 3))
        r_l, r_g, r_d = r[:, :1], r[:, 1:2], r[:, 2:3]
        g = state.gbest_x[None, :]
        vel = params.inertia * state.vel + params.cognitive * r_l * (state.pbest_x - x) + params.social * r_g * (g - x)
        # iteration t (1-based) about to be produced is state.iteration + 1; the term acts every div_iter-th move
        if state.iteration % params.div_iter == 0:
            vel = vel - state.gamma_c * r_d * (g - x)
        moved = x + vel
        # shorten components that would cross a bound so the particle lands on it
        new = np.clip(moved, sp.lower, sp.upper)
        vel = np.where(new != moved, new - x, vel)
        dj = sp.discrete_index
        if dj.size:
            snapped = sp.snap_nearest(new)
            u_step = rng.random((p, dj.size))
            u_side = rng.random((p, dj.size))
            for k, j in enumerate(dj):
                stochastic = u_step[:, k] < state.gamma_d[k]
                bracket = sp.snap_bracket(new, j, u_side[:, k] >= 0.5)
                snapped[:, j] = np.where(stochastic, bracket, snapped[:, j])
            new = snapped
            vel[:, dj] = new[:, dj] - x[:, dj]  # a discrete component's velocity is the move actually made
        return np.array(new), state.replace(x=new, vel=vel, rng_state=_rng_text(rng))

    # -- tell -------------------------------------------------------------------
    def tell(
        self,
        state: MDPSOState,
        x: np.ndarray,
        f: np.ndarray,
        v: np.ndarray | None,
        params: MDPSOParams,
        *,
        labels: np.ndarray | None = None,
    ) -> MDPSOState:
        """Record the evaluations of the population returned by :meth:`ask`.

        Args:
            state: the state returned with ``x`` by :meth:`ask`.
            x: (P, N_v) the evaluated positions.
            f: (P,) objectives; NaN counts as +inf.
            v: (P,) total constraint violations >= 0 (0 = feasible; None = unconstrained); NaN counts as +inf.
            params: hyper-parameters.
            labels: optional (P,) int per-particle labels to carry (e.g. the combination evaluated).

        Returns:
            The updated state: personal and global bests, diversity coefficients,
            stopping bookkeeping and one more history record.
        """
        p = state.x.shape[0]
        x = self.space.validate(x, field="x")
        if x.shape != state.x.shape:
            raise DesignError("x", f"wrong shape {x.shape}", f"{state.x.shape}, the population asked for")
        f = _clean(f, p, "f")
        v = np.zeros(p) if v is None else _clean(v, p, "v")
        if np.any(v < 0):
            raise DesignError("v", f"negative violation {v[v < 0][0]:g}", "total constraint violation >= 0")
        lab = state.labels if labels is None else _labels(labels, p)
        rng = state.rng
        u = rng.random(p)
        if state.iteration == 0:
            take = np.ones(p, dtype=bool)
        else:
            take = better(f, v, state.pbest_f, state.pbest_v, u)
        pbest_x = np.where(take[:, None], x, state.pbest_x)
        pbest_f = np.where(take, f, state.pbest_f)
        pbest_v = np.where(take, v, state.pbest_v)
        pbest_labels = np.where(take, lab, state.pbest_labels)
        i = argbest(pbest_f, pbest_v, rng)
        gbest_x, gbest_f, gbest_v, gbest_label = pbest_x[i], float(pbest_f[i]), float(pbest_v[i]), int(pbest_labels[i])
        div = diversity(x, gbest_x, self.space, params)

        # stopping bookkeeping (SPEC 9): infeasible best -> watch v; feasible best -> watch f
        if gbest_v > 0:
            improved = state.stall_ref_v - gbest_v > params.stall_tol
        else:
            improved = state.stall_ref_v > 0 or state.stall_ref_f - gbest_f > params.stall_tol
        if improved or state.iteration == 0:
            ref_f, ref_v, count = gbest_f, gbest_v, 0
        else:
            ref_f, ref_v, count = state.stall_ref_f, state.stall_ref_v, state.stall_count + 1

        now = time.perf_counter()
        wall = state.wall_s + (now - state.t_last)
        n_evals = state.n_evals + p
        record = IterationRecord(state.iteration + 1, gbest_f, gbest_v, div.D_c, n_evals, wall)
        return state.replace(
            x=x, f=f, v=v, labels=lab,
            pbest_x=pbest_x, pbest_f=pbest_f, pbest_v=pbest_v, pbest_labels=pbest_labels,
            gbest_x=gbest_x, gbest_f=gbest_f, gbest_v=gbest_v, gbest_label=gbest_label,
            gamma_c=div.gamma_c, gamma_d=div.gamma_d, diversity=div.D_c,
            iteration=state.iteration + 1, n_evals=n_evals,
            stall_ref_f=ref_f, stall_ref_v=ref_v, stall_count=count,
            rng_state=_rng_text(rng), history=(*state.history, record), wall_s=wall, t_last=now,
        )

    # -- stopping -----------------------------------------------------------------
    def stop_reason(self, state: MDPSOState, params: MDPSOParams) -> str | None:
        """Why the run should stop now, or None.

        ``"max_iter"``: the iteration budget is spent.  ``"stall_infeasible"``:
        the global best (hence every particle) is infeasible and its violation
        has not decreased by more than ``stall_tol`` in ``stall_iters``
        iterations.  ``"stall_feasible"``: the global best is feasible and its
        objective has not improved by more than ``stall_tol`` in ``stall_iters``
        iterations.
        """
        if state.iteration >= params.max_iter:
            return "max_iter"
        if params.stall_iters and state.iteration > 0 and state.stall_count >= params.stall_iters:
            return "stall_feasible" if state.gbest_v == 0 else "stall_infeasible"
        return None


def _labels(labels, p: int) -> np.ndarray:
    arr = np.asarray(labels)
    if arr.shape != (p,) or not (np.issubdtype(arr.dtype, np.integer) or np.all(arr == np.round(arr))):
        raise DesignError("labels", f"wrong shape or type {arr.shape} {arr.dtype}", f"({p},) integers")
    return arr.astype(np.int64)
