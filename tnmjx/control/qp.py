"""A batched, warm-started solver for small box-constrained QPs, in JAX.

    min_u  1/2 u' H u + g' u      s.t.  lo <= u <= hi      (u in R^n, H SPD)

for many QPs at once, laid out so that the QPs sharing a Hessian are the
columns of one (n, m) matrix: the products H u are then dense matrix
products, the fastest primitive on CPU for this size.

Written by hand: no maintained JAX library gives a batched, warm-started
box QP at this size (jaxopt is archived and not a dependency; osqp and
qpax-style interior-point solvers either do not batch in JAX or reach the
required accuracy only with many dense factorizations).  The MPC's QPs are
tiny (n = 10) and well conditioned (cond(H) <= ~5), so an exact method is
cheap: the **projected Newton method** of Bertsekas (1982), whose iterate,
once the optimal active set is identified, is the exact QP minimiser.

Iteration (all QPs of the batch at once, each with its own active set):

1. gradient ``q = H u + g`` and natural residual
   ``r = max_i |u_i - clip(u_i - q_i / H_ii, lo_i, hi_i)|`` (units of u);
2. epsilon-active set: ``u_i <= lo_i + eps`` with ``q_i > 0``, or
   ``u_i >= hi_i - eps`` with ``q_i < 0``, where ``eps = min(eps_max, r)``;
3. direction: Newton on the free set (``H_FF d_F = -q_F``, solved by an
   unrolled Cholesky factorisation, exact and vectorised over the batch),
   diagonally scaled gradient ``d_A = -q_A / H_AA`` on the active set;
4. projected Armijo search along ``clip(u + alpha d)``: the full step
   ``alpha = 1`` first; only when some QP of the batch rejects it, all trial
   steps ``alpha = 1, 1/2, ..., 2^-(n_steps-1)`` are evaluated at once (no
   serial backtracking) and the largest step meeting the Armijo condition
   is taken.

**Stopping rule.**  A QP stops when its natural residual ``r`` is at most
``tol_eff * scale``, with ``scale = max_i (hi_i - lo_i) / 2`` (for the MPC
the per-axis force bound) and ``tol_eff = max(tol, 64 eps_machine)`` so
that float32 runs do not chase an unreachable tolerance; every QP stops at
``max_iter`` iterations at the latest, and a QP whose step no longer
changes ``u`` (round-off floor, e.g. float32 with large gradients) stops
unconverged.  The loop runs while any QP of the
batch is still going; finished QPs are frozen.  ``r = 0`` exactly means the
KKT conditions hold: stationarity on the free set and the right multiplier
sign on the active set.  Iterates are always feasible: they are clipped to
the box, so a returned ``u`` never violates a bound, even before
convergence, and a component on a bound equals that bound exactly.
"""

from __future__ import annotations

import dataclasses
from typing import NamedTuple

import jax
import jax.numpy as jnp

from tnmjx.errors import DesignError


@dataclasses.dataclass(frozen=True)
class BoxQPConfig:
    """Options of :func:`solve_box_qp` (hashable: usable as a static jit argument).

    Attributes:
        tol: stopping tolerance on the natural KKT residual, relative to the
            half-width of the box (dimensionless).  Raised to 64 machine
            epsilons of the working dtype when smaller.
        max_iter: iteration cap per QP.
        eps_active: largest width of the epsilon-active band, relative to
            the half-width of the box.
        armijo: sufficient-decrease constant of the projected line search.
        n_steps: number of trial step lengths 1, 1/2, ... evaluated per iteration.
    """

    tol: float = 1e-10
    max_iter: int = 30
    eps_active: float = 1e-3
    armijo: float = 1e-4
    n_steps: int = 4

    def __post_init__(self):
        if not (self.tol > 0):
            raise DesignError("tol", f"{self.tol!r} must be positive", "> 0")
        if isinstance(self.max_iter, bool) or not isinstance(self.max_iter, int) or self.max_iter < 1:
            raise DesignError("max_iter", f"{self.max_iter!r} must be a positive integer", "integers >= 1")
        if not (self.eps_active > 0):
            raise DesignError("eps_active", f"{self.eps_active!r} must be positive", "> 0")
        if not (0 < self.armijo < 0.5):
            raise DesignError("armijo", f"{self.armijo!r} out of range", "(0, 0.5)")
        if isinstance(self.n_steps, bool) or not isinstance(self.n_steps, int) or self.n_steps < 1:
            raise DesignError("n_steps", f"{self.n_steps!r} must be a positive integer", "integers >= 1")


class BoxQPResult(NamedTuple):
    """Solution of a batch of box QPs.

    Attributes:
        u: (..., n, m) minimisers, one QP per column (feasible: within [lo, hi]).
        iterations: (..., m) int, projected-Newton iterations taken per QP.
        residual: (..., m) natural KKT residual at ``u``, units of u.
        converged: (..., m) bool, residual within tolerance.
    """

    u: jax.Array
    iterations: jax.Array
    residual: jax.Array
    converged: jax.Array


def masked_spd_solve(H: jax.Array, free: jax.Array, b: jax.Array) -> jax.Array:
    """Solve the free-set Newton systems ``H_FF x_F = b_F`` (``x = 0`` off F) for many QPs at once.

    Equivalent to solving ``M x = b_F`` with M = H on the free rows and
    columns and the identity elsewhere.  Written as an unrolled Cholesky
    factorisation on the scalar entries, each an array over the batch of
    QPs: for n ~ 10 and ~10^3 QPs this is several times faster on CPU than
    batched LAPACK calls, because every operation is one vectorised sweep
    over the batch and M is never built.

    Shapes:
        H: (..., n, n) SPD; free: (..., n, m) bool; b: (..., n, m) -> (..., n, m).
        Column c of ``free`` and ``b`` is one QP with Hessian H.
    """
    n = H.shape[-1]
    f = [free[..., i, :] for i in range(n)]

    def entry(i, j):
        if i == j:
            return jnp.where(f[i], H[..., i, i, None], 1.0)
        return jnp.where(f[i] & f[j], H[..., i, j, None], 0.0)

    L = [[None] * n for _ in range(n)]
    for j in range(n):
        s = entry(j, j)
        for k in range(j):
            s = s - L[j][k] * L[j][k]
        L[j][j] = jnp.sqrt(s)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, n):
            s = entry(i, j)
            for k in range(j):
                s = s - L[i][k] * L[j][k]
            L[i][j] = s * inv
    y = [None] * n
    for i in range(n):
        s = jnp.where(f[i], b[..., i, :], 0.0)
        for k in range(i):
            s = s - L[i][k] * y[k]
        y[i] = s / L[i][i]
    x = [None] * n
    for i in reversed(range(n)):
        s = y[i]
        for k in range(i + 1, n):
            s = s - L[k][i] * x[k]
        x[i] = s / L[i][i]
    return jnp.stack(x, axis=-2)


def natural_residual(H, g, lo, hi, u) -> jax.Array:
    """``max_i |u_i - clip(u_i - (H u + g)_i / H_ii, lo_i, hi_i)|`` per QP, (..., m), units of u.

    Zero exactly at the minimiser of the box QP.  Shapes as :func:`solve_box_qp`.
    """
    d = jnp.diagonal(H, axis1=-2, axis2=-1)[..., None]
    q = H @ u + g
    return jnp.max(jnp.abs(u - jnp.clip(u - q / d, lo, hi)), axis=-2)


def box_qp_objective(H, g, u) -> jax.Array:
    """``1/2 u'Hu + g'u`` per QP, (..., m).  Shapes as :func:`solve_box_qp`."""
    return jnp.sum(u * (0.5 * (H @ u) + g), axis=-2)


def solve_box_qp(H, g, lo, hi, u0=None, config: BoxQPConfig | None = None) -> BoxQPResult:
    """Minimise ``1/2 u'Hu + g'u`` over the box ``lo <= u <= hi``, for many QPs.

    Pure and jittable; the config is static.  See the module docstring for
    the method and the stopping rule.

    Shapes:
        H: (..., n, n) SPD Hessians (e.g. (B, N, N), one per rollout);
        g: (..., n, m): column c is the linear term of QP c, whose Hessian
            is H (the m QPs of a batch entry share it: for the MPC, its
            4 MUs x 3 axes);
        lo, hi: broadcastable to g, ``lo < hi``;
        u0: (..., n, m) warm start (clipped to the box); zeros when None.

    Args:
        config: a :class:`BoxQPConfig`; defaults when None.

    Returns:
        A :class:`BoxQPResult` with u (..., n, m) and per-QP (..., m)
        iterations, residual and converged.
    """
    config = BoxQPConfig() if config is None else config
    g = jnp.asarray(g)
    dtype = g.dtype
    if g.ndim < 2:
        raise ValueError(f"g has shape {g.shape}, expected (..., n, m)")
    n = g.shape[-2]
    H = jnp.asarray(H, dtype=dtype)
    if H.shape[-2:] != (n, n):
        raise ValueError(f"H has shape {H.shape}, expected (..., {n}, {n}) to match g {g.shape}")
    lo = jnp.broadcast_to(jnp.asarray(lo, dtype=dtype), g.shape)
    hi = jnp.broadcast_to(jnp.asarray(hi, dtype=dtype), g.shape)
    u = jnp.zeros_like(g) if u0 is None else jnp.broadcast_to(jnp.asarray(u0, dtype=dtype), g.shape)
    u = jnp.clip(u, lo, hi)
    S = config.n_steps
    m = g.shape[-1]

    diag = jnp.diagonal(H, axis1=-2, axis2=-1)[..., None]
    scale = 0.5 * jnp.max(hi - lo, axis=-2)
    tol = max(config.tol, 64 * float(jnp.finfo(dtype).eps)) * scale
    eps_max = (config.eps_active * scale)[..., None, :]
    alphas = jnp.repeat(0.5 ** jnp.arange(S, dtype=dtype), m)  # (S m,), step-major columns
    lo_s, hi_s, g_s = (jnp.tile(a, S) for a in (lo, hi, g))

    def residual(u, q):
        return jnp.max(jnp.abs(u - jnp.clip(u - q / diag, lo, hi)), axis=-2)

    def objective(u, q, g):
        # 1/2 u'Hu + g'u = 1/2 u'(q + g), with q = H u + g.
        return 0.5 * jnp.sum(u * (q + g), axis=-2)

    def body(carry):
        u, q, r, it = carry
        running = r > tol
        eps = jnp.minimum(eps_max, r[..., None, :])
        active = ((u <= lo + eps) & (q > 0)) | ((u >= hi - eps) & (q < 0))
        free = ~active
        d = jnp.where(free, masked_spd_solve(H, free, -q), -q / diag)
        f0 = objective(u, q, g)

        def full_step(_):
            # The Newton step alone: accepted by nearly every QP of a warm-started tick.
            trial = jnp.clip(u + d, lo, hi)
            q_trial = H @ trial + g
            f_trial = objective(trial, q_trial, g)
            ok = f_trial <= f0 + config.armijo * jnp.sum(q * (trial - u), axis=-2)
            return trial, q_trial, f_trial, ok

        def line_search(_):
            # All S trial steps at once, as S m columns of one matrix product.
            trial = jnp.clip(jnp.tile(u, S) + alphas * jnp.tile(d, S), lo_s, hi_s)
            q_trial = H @ trial + g_s
            f_trial = objective(trial, q_trial, g_s).reshape(trial.shape[:-2] + (S, m))
            decrease = jnp.sum(jnp.tile(q, S) * (trial - jnp.tile(u, S)), axis=-2).reshape(f_trial.shape)
            ok = f_trial <= f0[..., None, :] + config.armijo * decrease
            # The largest admissible step; failing that (round-off level only) the best trial point.
            pick = jnp.where(jnp.any(ok, axis=-2), jnp.argmax(ok, axis=-2), jnp.argmin(f_trial, axis=-2))
            trial = trial.reshape(trial.shape[:-1] + (S, m))
            q_trial = q_trial.reshape(trial.shape)
            u_new = jnp.take_along_axis(trial, pick[..., None, None, :], axis=-2)[..., 0, :]
            q_new = jnp.take_along_axis(q_trial, pick[..., None, None, :], axis=-2)[..., 0, :]
            f_new = jnp.take_along_axis(f_trial, pick[..., None, :], axis=-2)[..., 0, :]
            # Never accept an increase: this guards the round-off regime at the optimum.
            return u_new, q_new, f_new, f_new <= f0

        first = full_step(None)
        u_new, q_new, _, accept = jax.lax.cond(
            jnp.all(first[3] | ~running), lambda _: first, line_search, None
        )
        accept = accept & running
        # A QP whose step was refused or left u unchanged has stalled at round-off (float32 with
        # large gradients): stop it; its true residual is reported at the end.
        progress = accept & jnp.any(u_new != u, axis=-2)
        u = jnp.where(progress[..., None, :], u_new, u)
        q = jnp.where(progress[..., None, :], q_new, q)
        r = jnp.where(progress, residual(u, q), jnp.where(running, 0.0, r))
        return u, q, r, it + running.astype(it.dtype)

    def cond(carry):
        _, _, r, it = carry
        return jnp.any(r > tol) & (jnp.max(it) < config.max_iter)

    q0 = H @ u + g
    r0 = residual(u, q0)
    it0 = jnp.zeros(r0.shape, dtype=jnp.int32)
    u, q, _, it = jax.lax.while_loop(cond, body, (u, q0, r0, it0))
    r = residual(u, q)
    return BoxQPResult(u=u, iterations=it, residual=r, converged=r <= tol)
