"""Zero-order hold of the MU double integrator against python-control's c2d (SPEC section 4)."""

import control
import jax.numpy as jnp
import numpy as np
import pytest

from tnmjx.control import zoh_axis, zoh_double_integrator


def _c2d(m, dt):
    Ac = np.block([[np.zeros((3, 3)), np.eye(3)], [np.zeros((3, 3)), np.zeros((3, 3))]])
    Bc = np.vstack([np.zeros((3, 3)), np.eye(3) / m])
    sysd = control.c2d(control.ss(Ac, Bc, np.eye(6), np.zeros((6, 3))), dt, method="zoh")
    return np.asarray(sysd.A), np.asarray(sysd.B)


@pytest.mark.parametrize("m", [2.023, 2.37, 3.0, 3.6])
@pytest.mark.parametrize("dt", [0.05, 0.01, 0.2])
def test_matches_c2d(m, dt):
    A, B = zoh_double_integrator(m, dt)
    A_ref, B_ref = _c2d(m, dt)
    np.testing.assert_allclose(A, A_ref, rtol=0, atol=1e-12)
    np.testing.assert_allclose(B, B_ref, rtol=0, atol=1e-12)


def test_batched_jax_and_per_axis():
    masses = np.array([2.023, 2.6, 3.6])
    A, B = zoh_double_integrator(masses, 0.05)
    Aj, Bj = zoh_double_integrator(jnp.asarray(masses), 0.05)
    assert A.shape == (3, 6, 6) and B.shape == (3, 6, 3)
    np.testing.assert_allclose(Aj, A, atol=1e-15)
    np.testing.assert_allclose(Bj, B, atol=1e-15)
    a, b = zoh_axis(masses, 0.05)
    for k, m in enumerate(masses):
        A_ref, B_ref = _c2d(m, 0.05)
        for ax in range(3):
            idx = [ax, 3 + ax]
            np.testing.assert_allclose(a, A_ref[np.ix_(idx, idx)], atol=1e-12)
            np.testing.assert_allclose(b[k], B_ref[idx, ax], atol=1e-12)
