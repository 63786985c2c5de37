"""Batched MPC of the MUs (SPEC section 4), in JAX.

Per MU and tick the SPEC's QP is

    min  (x_N - x_N,r)' Q_N (x_N - x_N,r) + sum_{k<N} (x_k - x_k,r)' Q (x_k - x_k,r) + u_k' R u_k
    s.t. x_{k+1} = A x_k + B u_k,   |u_k,j| <= F_max / sqrt(3),

with (A, B) the zero-order hold of the double integrator.  A, B, Q, Q_N, R
are block-diagonal over the three axes, so the QP splits into three
independent QPs, one per axis, each in the 10 inputs u_0..u_9 of that axis.
Condensing the dynamics (x_k as an affine function of the inputs) gives, per
axis, ``1/2 U'HU + g'U + c`` with

    H = 2 (Gp' Wp Gp + Gv' Wv Gv + r I),   g = 2 (Gp' Wp e_p + Gv' Wv e_v),

Gp[k-1, j] = (k - 1 - j + 1/2) dt^2 / m and Gv[k-1, j] = dt / m for j < k
(k = 1..N), e_p, e_v the free-response errors against the reference, and
Wp, Wv the position and velocity weights of stages 1..N (the stage-0 term
does not depend on U and goes into c).  H depends only on the mass and dt:
it is computed once per rollout by :func:`init` and shared by the rollout's
four MUs and three axes.  The box QPs are solved by
:func:`tnmjx.control.qp.solve_box_qp` (projected Newton), warm-started from
the previous tick's plan shifted by one step.

The reference states are x_k,r = the reference path at t + k dt, k = 0..N;
for horizon steps past t_f the cubic is continued (**[choice]**,
``MPCConfig.beyond_t_f``), and the applied force is zero for t >= t_f.  A
saturated force equals the bound F_max / sqrt(3) exactly (the solver clips
to it), and no returned input exceeds it.

Interface: ``state = init(mass, F_max, path, config)``, then every tick
``force, state = step(measured_state, t, state)``.  Both are pure; the
library does not jit, callers do (``jax.jit(step)``; the config travels in
the state as static data).  ``MPCConfig(backend="osqp")`` makes ``step``
solve the same QPs with osqp instead (numpy, not jittable), for checks.

Shapes: B rollouts, 4 MUs, N the horizon; per-rollout mass and F_max are
(B,) arrays.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from tnmjx.control.qp import BoxQPConfig, solve_box_qp
from tnmjx.control.reference import ReferencePath, reference_state
from tnmjx.errors import DesignError, TnmjxError

N_MU = 4


@dataclasses.dataclass(frozen=True)
class MPCConfig:
    """MPC settings (SPEC section 4).  Hashable: it is static data under jit.

    Attributes:
        horizon: prediction horizon N, ticks.
        dt: control period dt_c, s.
        q_pos, q_vel: stage weights on position (1/m^2) and velocity (s^2/m^2) errors, per axis.
        q_pos_terminal, q_vel_terminal: terminal weights (Q_N), same units.
        r: input weight, 1/N^2, per axis.
        beyond_t_f: **[choice]** reference of the horizon steps past t_f:
            ``"cubic"`` (default) extends the minimum-energy cubic, so the
            controller does not preview the acceleration step of the
            coasting line and arrives on (r_final, v_final); ``"coast"``
            uses the straight line at v_final (see :mod:`tnmjx.control.reference`).
        solver: box-QP solver options (tolerance and iteration cap).
        backend: ``"jax"`` (the batched JAX solver) or ``"osqp"`` (the
            reference: each MU's full, uncondensed QP solved by osqp; not jittable).
    """

    horizon: int = 10
    dt: float = 0.05
    q_pos: float = 10.0
    q_vel: float = 1.0
    q_pos_terminal: float = 10.0
    q_vel_terminal: float = 1.0
    r: float = 0.01
    beyond_t_f: str = "cubic"
    solver: BoxQPConfig = dataclasses.field(default_factory=BoxQPConfig)
    backend: str = "jax"

    def __post_init__(self):
        if isinstance(self.horizon, bool) or not isinstance(self.horizon, int) or self.horizon < 1:
            raise DesignError("horizon", f"{self.horizon!r} must be a positive integer", "integers >= 1")
        for name in ("dt", "r"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value > 0):
                raise DesignError(name, f"{value!r} must be finite and positive", "> 0")
        for name in ("q_pos", "q_vel", "q_pos_terminal", "q_vel_terminal"):
            value = getattr(self, name)
            if not (np.isfinite(value) and value >= 0):
                raise DesignError(name, f"{value!r} must be finite and non-negative", ">= 0")
        if self.beyond_t_f not in ("cubic", "coast"):
            raise DesignError("beyond_t_f", f"unknown continuation {self.beyond_t_f!r}", "'cubic' or 'coast'")
        if self.backend not in ("jax", "osqp"):
            raise DesignError("backend", f"unknown backend {self.backend!r}", "'jax' or 'osqp'")

    @property
    def Q(self) -> np.ndarray:
        """Stage weight on [r; v], (6, 6)."""
        return np.diag([self.q_pos] * 3 + [self.q_vel] * 3)

    @property
    def Q_N(self) -> np.ndarray:
        """Terminal weight on [r; v], (6, 6)."""
        return np.diag([self.q_pos_terminal] * 3 + [self.q_vel_terminal] * 3)

    @property
    def R(self) -> np.ndarray:
        """Input weight, (3, 3)."""
        return self.r * np.eye(3)


@functools.partial(
    jax.tree_util.register_dataclass,
    data_fields=["path", "mass", "u_max", "H", "Gp", "Gv", "plan", "iterations", "residual"],
    meta_fields=["config"],
)
@dataclasses.dataclass(frozen=True)
class MPCState:
    """Immutable MPC state, a pytree (the config is static).

    Attributes:
        path: the MUs' :class:`ReferencePath`, batch (B, 4).
        mass: (B,) MU mass, kg.
        u_max: (B,) per-axis force bound F_max / sqrt(3), N.
        H: (B, N, N) per-axis condensed Hessian, 1/N^2.
        Gp: (B, N, N) input-to-position map, m/N.
        Gv: (B, N, N) input-to-velocity map, m/(s N).
        plan: (B, N, 12) last optimal input sequences, N; column 3 i + j is
            MU i (0-based), axis j (the box-QP solver's layout).
        iterations: (B, 4, 3) int, solver iterations of the last tick.
        residual: (B, 4, 3) KKT residual of the last tick, N.
        config: the :class:`MPCConfig`.
    """

    path: ReferencePath
    mass: jax.Array
    u_max: jax.Array
    H: jax.Array
    Gp: jax.Array
    Gv: jax.Array
    plan: jax.Array
    iterations: jax.Array
    residual: jax.Array
    config: MPCConfig

    def replace(self, **changes) -> MPCState:
        return dataclasses.replace(self, **changes)


def _stage_weights(config: MPCConfig):
    N = config.horizon
    wp = np.full(N, config.q_pos)
    wv = np.full(N, config.q_vel)
    wp[-1], wv[-1] = config.q_pos_terminal, config.q_vel_terminal
    return wp, wv


def condensed_maps(mass, config: MPCConfig):
    """Input-to-state maps of one axis over the horizon.

    Args:
        mass: (...) kg.

    Returns:
        Gp, Gv: (..., N, N); row k-1 gives position (m) and velocity (m/s)
        at step k = 1..N per unit input (N) at step j.
    """
    N, dt = config.horizon, config.dt
    k = np.arange(1, N + 1)[:, None]
    j = np.arange(N)[None, :]
    gp = np.where(j < k, (k - 1 - j + 0.5) * dt**2, 0.0)
    gv = np.where(j < k, dt, 0.0)
    m = jnp.asarray(mass)[..., None, None]
    return jnp.asarray(gp, m.dtype) / m, jnp.asarray(gv, m.dtype) / m


def condensed_hessian(mass, config: MPCConfig):
    """Per-axis condensed Hessian H (..., N, N), 1/N^2, for MU mass (...) kg."""
    Gp, Gv = condensed_maps(mass, config)
    wp, wv = (jnp.asarray(w, Gp.dtype) for w in _stage_weights(config))
    GpT = jnp.swapaxes(Gp, -1, -2)
    GvT = jnp.swapaxes(Gv, -1, -2)
    H = GpT @ (wp[:, None] * Gp) + GvT @ (wv[:, None] * Gv)
    return 2.0 * (H + config.r * jnp.eye(config.horizon, dtype=Gp.dtype))


def _concrete(x) -> bool:
    return not isinstance(x, jax.core.Tracer)


def _check_positive(name, x, shape=None):
    if shape is not None and jnp.shape(x) != shape:
        raise DesignError(name, f"wrong shape {jnp.shape(x)}", f"{shape}")
    if _concrete(x):
        arr = np.asarray(x, dtype=float)
        if not np.all(np.isfinite(arr)) or np.any(arr <= 0):
            raise DesignError(name, f"non-positive or non-finite value in {arr.ravel()[:8].tolist()}", "finite, > 0")


def _axis_bound(F_max):
    # XLA's CPU division may round up by one ulp; numpy's is correctly rounded, so that a
    # saturated force equals F_max / sqrt(3) as computed anywhere else.  Traced: within one ulp.
    if _concrete(F_max):
        return jnp.asarray(np.asarray(F_max) / np.sqrt(np.asarray(3.0, np.asarray(F_max).dtype)), F_max.dtype)
    return F_max / jnp.sqrt(jnp.asarray(3.0, F_max.dtype))


def init(mass, F_max, path: ReferencePath, config: MPCConfig | None = None) -> MPCState:
    """Build the MPC state for B rollouts of 4 MUs.

    Args:
        mass: (B,) MU mass m_MU + m_T per rollout, kg, > 0.
        F_max: (B,) thruster force limit per rollout, N, > 0; each axis is
            bounded by F_max / sqrt(3).
        path: :class:`ReferencePath` of batch shape (B, 4) (coeffs (B, 4, 4, 3)).
        config: an :class:`MPCConfig`; the defaults are the SPEC's.

    Returns:
        An :class:`MPCState` with a zero plan.

    Raises:
        DesignError: non-positive or non-finite mass or F_max, shapes that do
            not match, a non-finite path or a non-positive t_f.
    """
    config = MPCConfig() if config is None else config
    mass = jnp.asarray(mass)
    if mass.ndim != 1:
        raise DesignError("mass", f"wrong shape {mass.shape}", "(B,), one per rollout")
    B = mass.shape[0]
    if not jnp.issubdtype(mass.dtype, jnp.floating):
        mass = mass.astype(jnp.result_type(float))
    dtype = mass.dtype
    _check_positive("mass", mass)
    F_max = jnp.asarray(F_max, dtype=dtype)
    _check_positive("F_max", F_max, (B,))
    coeffs = jnp.asarray(path.coeffs, dtype=dtype)
    if coeffs.shape != (B, N_MU, 4, 3):
        raise DesignError("path.coeffs", f"wrong shape {coeffs.shape}", f"({B}, {N_MU}, 4, 3)")
    path = ReferencePath(
        coeffs,
        jnp.broadcast_to(jnp.asarray(path.t_f, dtype=dtype), (B, N_MU)),
        jnp.broadcast_to(jnp.asarray(path.r_final, dtype=dtype), (B, N_MU, 3)),
        jnp.broadcast_to(jnp.asarray(path.v_final, dtype=dtype), (B, N_MU, 3)),
    )
    _check_positive("path.t_f", path.t_f)
    if _concrete(coeffs) and not all(bool(jnp.all(jnp.isfinite(a))) for a in path):
        raise DesignError("path", "non-finite reference-path data", "finite numbers")
    Gp, Gv = condensed_maps(mass, config)
    N = config.horizon
    return MPCState(
        path=path,
        mass=mass,
        u_max=_axis_bound(F_max),
        H=condensed_hessian(mass, config),
        Gp=Gp,
        Gv=Gv,
        plan=jnp.zeros((B, N, 3 * N_MU), dtype),
        iterations=jnp.zeros((B, N_MU, 3), jnp.int32),
        residual=jnp.zeros((B, N_MU, 3), dtype),
        config=config,
    )


def horizon_reference(path: ReferencePath, t, config: MPCConfig):
    """Reference states at t + k dt, k = 0..N.

    Args:
        path: batch (B, 4).
        t: scalar or (B,) current time, s.

    Returns:
        (B, 4, N + 1, 6) reference states [r; v], m and m/s.
    """
    ks = jnp.arange(config.horizon + 1, dtype=path.coeffs.dtype) * config.dt
    t = jnp.asarray(t, dtype=path.coeffs.dtype)
    tk = (jnp.reshape(t, (1, -1)) + ks[:, None])[..., None]  # (N+1, B or 1, 1)
    r, v, _ = reference_state(path, tk, beyond=config.beyond_t_f)  # (N+1, B, 4, 3)
    return jnp.moveaxis(jnp.concatenate([r, v], axis=-1), 0, 2)


def check_measured_state(measured_state, B: int):
    """Validate a (B, 4, 6) measured state; finiteness is checked when concrete.

    Raises:
        DesignError: wrong shape, or NaN/inf outside a trace.
    """
    if jnp.shape(measured_state) != (B, N_MU, 6):
        raise DesignError("measured_state", f"wrong shape {jnp.shape(measured_state)}", f"({B}, {N_MU}, 6): [r; v]")
    if _concrete(measured_state) and not np.all(np.isfinite(np.asarray(measured_state))):
        raise DesignError("measured_state", "non-finite value", "finite numbers")


def mpc_qp(measured_state, t, state: MPCState):
    """The per-axis condensed QPs of one tick: ``1/2 U'HU + g'U + c``, |U| <= u_max.

    Args:
        measured_state: (B, 4, 6) [r; v], m and m/s.
        t: scalar or (B,) time, s.
        state: an :class:`MPCState`.

    Returns:
        H: (B, N, N); g: (B, N, 12), column 3 i + j for MU i, axis j;
        c: (B, 12), such that the SPEC objective of MU i is the sum over
        its three axes of ``1/2 U'HU + g'U + c``; u_max: (B,) bound, N.
    """
    config = state.config
    x = jnp.asarray(measured_state, dtype=state.mass.dtype)
    B = x.shape[0]
    xr = horizon_reference(state.path, t, config)  # (B, 4, N+1, 6)
    N, dt = config.horizon, config.dt
    # Per-axis columns: (B, 1, 12) initial states, (B, N+1, 12) references.
    p0 = x[..., :3].reshape(B, 1, 3 * N_MU)
    v0 = x[..., 3:].reshape(B, 1, 3 * N_MU)
    pr = jnp.moveaxis(xr[..., :3], 2, 1).reshape(B, N + 1, 3 * N_MU)
    vr = jnp.moveaxis(xr[..., 3:], 2, 1).reshape(B, N + 1, 3 * N_MU)
    kdt = (jnp.arange(1, N + 1, dtype=x.dtype) * dt)[:, None]
    e_p = p0 + kdt * v0 - pr[:, 1:]
    e_v = v0 - vr[:, 1:]
    wp, wv = (jnp.asarray(w, x.dtype)[:, None] for w in _stage_weights(config))
    g = 2.0 * (jnp.swapaxes(state.Gp, -1, -2) @ (wp * e_p) + jnp.swapaxes(state.Gv, -1, -2) @ (wv * e_v))
    c = (
        jnp.sum(wp * e_p**2 + wv * e_v**2, axis=-2)
        + config.q_pos * (p0[:, 0] - pr[:, 0]) ** 2
        + config.q_vel * (v0[:, 0] - vr[:, 0]) ** 2
    )
    return state.H, g, c, state.u_max


def _shift(plan):
    return jnp.concatenate([plan[:, 1:], plan[:, -1:]], axis=1)


def _thrust_on(t, state: MPCState):
    t = jnp.asarray(t, dtype=state.mass.dtype)
    return (jnp.reshape(t, (-1, 1)) < state.path.t_f)[..., None]  # (B, 4, 1)


def step(measured_state, t, state: MPCState):
    """One control tick for all rollouts and MUs.

    Args:
        measured_state: (B, 4, 6) measured MU states [r; v], m and m/s.
        t: scalar or (B,) time, s.
        state: the :class:`MPCState` of the previous tick (or of :func:`init`).

    Returns:
        force: (B, 4, 3) thrust to hold for the next dt, N; each component
            within +-F_max / sqrt(3); zero where t >= t_f.
        state: the updated :class:`MPCState` (plan, iterations, residual).

    Raises:
        DesignError: wrong shape of ``measured_state``, or non-finite values
            when called outside a trace (under jit, non-finite inputs give
            non-finite forces, for the caller's numerical-failure flag).
    """
    B = state.mass.shape[0]
    check_measured_state(measured_state, B)
    if state.config.backend == "osqp":
        return _step_osqp(measured_state, t, state)
    H, g, _, u_max = mpc_qp(measured_state, t, state)
    bound = u_max[:, None, None]
    res = solve_box_qp(H, g, -bound, bound, _shift(state.plan), state.config.solver)
    force = jnp.where(_thrust_on(t, state), res.u[:, 0].reshape(B, N_MU, 3), 0.0)
    return force, state.replace(
        plan=res.u,
        iterations=res.iterations.reshape(B, N_MU, 3),
        residual=res.residual.reshape(B, N_MU, 3),
    )


def _step_osqp(measured_state, t, state: MPCState):
    from tnmjx.control import osqp_ref
    from tnmjx.control.discretize import zoh_double_integrator

    if not (_concrete(measured_state) and _concrete(t) and _concrete(state.mass)):
        raise TnmjxError("the osqp backend runs in numpy and cannot be traced (jit/vmap); use backend='jax'")
    config = state.config
    x = np.asarray(measured_state, dtype=float)
    xr = np.asarray(horizon_reference(state.path, t, config), dtype=float)
    mass = np.asarray(state.mass, dtype=float)
    u_max = np.asarray(state.u_max, dtype=float)
    B = mass.shape[0]
    plan = np.zeros((B, config.horizon, N_MU, 3))
    for b in range(B):
        A, Bm = zoh_double_integrator(mass[b], config.dt)
        for i in range(N_MU):
            plan[b, :, i], _ = osqp_ref.solve_mpc_osqp(A, Bm, x[b, i], xr[b, i], u_max[b], config)
    plan = jnp.asarray(plan.reshape(B, config.horizon, 3 * N_MU), dtype=state.mass.dtype)
    force = jnp.where(_thrust_on(t, state), plan[:, 0].reshape(B, N_MU, 3), 0.0)
    zeros = jnp.zeros((B, N_MU, 3), dtype=plan.dtype)
    return force, state.replace(plan=plan, iterations=zeros.astype(jnp.int32), residual=zeros)


#: ``jax.jit(step)``, a convenience for callers (the config is static in the state).
step_jit = jax.jit(step)
