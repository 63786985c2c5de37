"""The MPC QP posed for osqp: the reference solver of the checks (SPEC section 4).

This is the study's formulation, kept independent of the condensing in
:mod:`tnmjx.control.mpc`: per MU one sparse QP in the stacked states and
inputs z = [x_0, ..., x_N, u_0, ..., u_{N-1}] (6 (N+1) + 3 N variables), with
the dynamics and x_0 = measured state as equality constraints and the
per-axis force bounds as inequalities.  numpy and scipy only; not jittable.

The checks run osqp with tight tolerances and solution polishing
(:data:`REFERENCE_SETTINGS`); the benchmark may use other settings.
"""

from __future__ import annotations

import numpy as np
import osqp
import scipy.sparse as sp

#: osqp settings of the reference solves.
REFERENCE_SETTINGS = dict(eps_abs=1e-9, eps_rel=1e-9, polishing=True, max_iter=200_000, verbose=False)


def _blocks(config):
    N = config.horizon
    Q, Q_N, R = config.Q, config.Q_N, config.R
    P = sp.block_diag([sp.kron(sp.eye(N), Q), Q_N, sp.kron(sp.eye(N), R)], format="csc")
    return 2.0 * P


def qp_matrices(A, B, x0, x_ref, u_max, config):
    """osqp data (P, q, A_c, l, u) and the objective constant of one MU's QP.

    Args:
        A: (6, 6), B: (6, 3) discrete dynamics.
        x0: (6,) measured state [r; v].
        x_ref: (N + 1, 6) reference states.
        u_max: per-axis force bound, N.
        config: an :class:`tnmjx.control.mpc.MPCConfig`.

    Returns:
        P (csc), q (n,), A_c (csc), l, u, const: the SPEC objective equals
        ``1/2 z'Pz + q'z + const``.
    """
    N = config.horizon
    nx, nu = 6, 3
    x_ref = np.asarray(x_ref, dtype=float)
    weights = [config.Q] * N + [config.Q_N]
    q_x = np.concatenate([-2.0 * W @ xr for W, xr in zip(weights, x_ref, strict=True)])
    q = np.concatenate([q_x, np.zeros(N * nu)])
    const = float(sum(xr @ W @ xr for W, xr in zip(weights, x_ref, strict=True)))
    Ax = sp.kron(sp.eye(N + 1), -sp.eye(nx)) + sp.kron(sp.eye(N + 1, k=-1), sp.csc_matrix(A))
    Bu = sp.kron(sp.vstack([sp.csc_matrix((1, N)), sp.eye(N)]), sp.csc_matrix(B))
    A_eq = sp.hstack([Ax, Bu])
    l_eq = np.concatenate([-np.asarray(x0, dtype=float), np.zeros(N * nx)])
    A_in = sp.hstack([sp.csc_matrix((N * nu, (N + 1) * nx)), sp.eye(N * nu)])
    A_c = sp.vstack([A_eq, A_in], format="csc")
    l = np.concatenate([l_eq, -u_max * np.ones(N * nu)])
    u = np.concatenate([l_eq, u_max * np.ones(N * nu)])
    return _blocks(config), q, A_c, l, u, const


def solve_mpc_osqp(A, B, x0, x_ref, u_max, config, settings=None):
    """Solve one MU's MPC QP with osqp.

    Args: as :func:`qp_matrices`; ``settings`` override :data:`REFERENCE_SETTINGS`.

    Returns:
        u: (N, 3) optimal inputs, N; objective: the SPEC objective at the solution.

    Raises:
        RuntimeError: osqp did not report a solved problem.
    """
    P, q, A_c, l, u, const = qp_matrices(A, B, x0, x_ref, u_max, config)
    solver = osqp.OSQP()
    solver.setup(P, q, A_c, l, u, **{**REFERENCE_SETTINGS, **(settings or {})})
    res = solver.solve(raise_error=False)
    if res.info.status_val not in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE):
        raise RuntimeError(f"osqp: {res.info.status}")
    N = config.horizon
    u_opt = np.asarray(res.x[(N + 1) * 6 :]).reshape(N, 3)
    return u_opt, float(res.info.obj_val) + const


class OsqpMPC:
    """One MU's QP set up once in osqp and re-solved per tick (the study's serial loop).

    Only q (the reference) and l, u (the measured state) change between
    ticks; osqp warm-starts from its previous solution.
    """

    def __init__(self, A, B, u_max, config, settings=None):
        self.config = config
        N = config.horizon
        P, q, A_c, l, u, _ = qp_matrices(A, B, np.zeros(6), np.zeros((N + 1, 6)), u_max, config)
        self._l, self._u = l, u
        weights = np.concatenate([np.diag(config.Q)] * N + [np.diag(config.Q_N)])
        self._qx = -2.0 * weights  # the weights are diagonal: q_x = -2 W x_ref
        self._q = q
        self._solver = osqp.OSQP()
        self._solver.setup(P, q, A_c, l, u, **{**REFERENCE_SETTINGS, **(settings or {})})

    def solve(self, x0, x_ref) -> np.ndarray:
        """Optimal inputs (N, 3) for measured state x0 (6,) and reference (N + 1, 6)."""
        N = self.config.horizon
        self._q[: (N + 1) * 6] = self._qx * np.ravel(x_ref)
        self._l[:6] = -x0
        self._u[:6] = -x0
        self._solver.update(q=self._q, l=self._l, u=self._u)
        res = self._solver.solve(raise_error=False)
        return np.asarray(res.x[(N + 1) * 6 :]).reshape(N, 3)


def mpc_cost(A, B, x0, x_ref, u, config) -> float:
    """The SPEC objective of inputs u (N, 3) by simulating x_{k+1} = A x_k + B u_k."""
    x = np.asarray(x0, dtype=float)
    Q, Q_N, R = config.Q, config.Q_N, config.R
    J = 0.0
    for k in range(config.horizon):
        e = x - x_ref[k]
        J += e @ Q @ e + u[k] @ R @ u[k]
        x = A @ x + B @ u[k]
    e = x - x_ref[config.horizon]
    return float(J + e @ Q_N @ e)
