"""The batched projected-Newton box-QP solver against osqp and the KKT conditions."""

import jax
import jax.numpy as jnp
import numpy as np
import osqp
import pytest
import scipy.sparse as sp

from tnmjx.control import BoxQPConfig, solve_box_qp
from tnmjx.control.qp import box_qp_objective, masked_spd_solve, natural_residual
from tnmjx.errors import DesignError


def _problems(seed, B=20, n=10, m=6, cond=20.0):
    rng = np.random.default_rng(seed)
    Qm, _ = np.linalg.qr(rng.normal(size=(B, n, n)))
    eig = np.exp(rng.uniform(0, np.log(cond), size=(B, n)))
    H = np.einsum("bij,bj,bkj->bik", Qm, eig, Qm)
    g = rng.normal(size=(B, n, m)) * rng.choice([0.1, 1.0, 10.0, 100.0], size=(B, 1, m))
    hi = rng.uniform(0.5, 3.0, size=(B, 1, m))
    return H, g, -hi, hi


def test_matches_osqp_and_kkt():
    H, g, lo, hi = _problems(0)
    res = jax.jit(solve_box_qp)(H, g, lo, hi)
    assert bool(jnp.all(res.converged))
    u = np.asarray(res.u)
    assert np.all((u >= lo) & (u <= hi))
    B, n, m = g.shape
    for b in range(B):
        for c in range(m):
            s = osqp.OSQP()
            s.setup(
                sp.csc_matrix(H[b]), g[b, :, c], sp.eye(n, format="csc"), np.full(n, lo[b, 0, c]),
                np.full(n, hi[b, 0, c]), eps_abs=1e-10, eps_rel=1e-10, polishing=True, verbose=False,
                max_iter=100_000,
            )
            x = s.solve(raise_error=False).x
            np.testing.assert_allclose(u[b, :, c], x, atol=1e-6)
    # KKT: the multipliers -q have the right sign on the active bounds, q = 0 on the free set.
    q = np.einsum("bij,bjc->bic", H, u) + g
    at_lo, at_hi = u == lo, u == hi
    free = ~(at_lo | at_hi)
    assert np.all(np.abs(q[free]) <= 1e-8 * np.abs(g).max())
    assert np.all(q[at_lo] >= -1e-9) and np.all(q[at_hi] <= 1e-9)


def test_warm_start_at_solution_takes_no_iteration():
    H, g, lo, hi = _problems(1)
    f = jax.jit(solve_box_qp)
    res = f(H, g, lo, hi)
    again = f(H, g, lo, hi, res.u)
    np.testing.assert_array_equal(again.iterations, 0)
    np.testing.assert_array_equal(again.u, res.u)


def test_iteration_cap_keeps_feasibility():
    H, g, lo, hi = _problems(2, cond=1e3)
    solve = jax.jit(solve_box_qp, static_argnames="config")
    res = solve(H, g, lo, hi, config=BoxQPConfig(max_iter=1))
    assert int(res.iterations.max()) <= 1
    assert np.all((np.asarray(res.u) >= lo) & (np.asarray(res.u) <= hi))
    full = solve(H, g, lo, hi)
    assert np.all(np.asarray(box_qp_objective(H, g, full.u)) <= np.asarray(box_qp_objective(H, g, res.u)) + 1e-12)
    np.testing.assert_allclose(natural_residual(H, g, lo, hi, full.u), full.residual, atol=1e-14)


def test_masked_solve():
    rng = np.random.default_rng(3)
    A = rng.normal(size=(5, 8, 8))
    H = A @ np.swapaxes(A, 1, 2) + 8 * np.eye(8)
    free = rng.random((5, 8, 3)) > 0.4
    b = rng.normal(size=(5, 8, 3))
    x = np.asarray(masked_spd_solve(H, free, b))
    for k in range(5):
        for c in range(3):
            F = free[k, :, c]
            ref = np.zeros(8)
            ref[F] = np.linalg.solve(H[k][np.ix_(F, F)], b[k, F, c])
            np.testing.assert_allclose(x[k, :, c], ref, atol=1e-12)


def test_config_checks():
    with pytest.raises(DesignError, match="max_iter"):
        BoxQPConfig(max_iter=0)
    with pytest.raises(DesignError, match="tol"):
        BoxQPConfig(tol=0.0)
    with pytest.raises(ValueError, match="H has shape"):
        solve_box_qp(np.eye(3), np.zeros((4, 2)), -1, 1)
