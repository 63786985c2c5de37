"""Propellant mass (SPEC section 4)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tnmjx.control import G_E, propellant_mass
from tnmjx.errors import DesignError


def test_constant_force_closed_form():
    # Constant force F on each MU for t_f = 25 s at 20 Hz: m_prop = 4 |F| t_f / (g_e I_sp).
    F = np.array([1.0, -2.0, 0.5])
    forces = np.broadcast_to(F, (500, 4, 3))
    I_sp = 60.0
    expected = 4 * np.linalg.norm(F) * 25.0 / (9.81 * I_sp)
    np.testing.assert_allclose(propellant_mass(forces, I_sp, 0.05), expected, rtol=1e-12)
    assert G_E == 9.81


def test_batched_and_jax():
    rng = np.random.default_rng(0)
    forces = rng.normal(size=(3, 100, 4, 3))
    I_sp = np.array([60.0, 250.0, 277.0])
    m = propellant_mass(forces, I_sp, 0.05)
    assert m.shape == (3,)
    for k in range(3):
        np.testing.assert_allclose(m[k], propellant_mass(forces[k], I_sp[k], 0.05), rtol=1e-14)
    mj = jax.jit(lambda f, i: propellant_mass(f, i, 0.05))(jnp.asarray(forces), jnp.asarray(I_sp))
    np.testing.assert_allclose(mj, m, rtol=1e-12)
    # Zero thrust after t_f costs nothing.
    padded = np.concatenate([forces, np.zeros((3, 50, 4, 3))], axis=1)
    np.testing.assert_allclose(propellant_mass(padded, I_sp, 0.05), m, rtol=1e-14)


def test_bad_inputs():
    with pytest.raises(DesignError, match="I_sp"):
        propellant_mass(np.zeros((10, 4, 3)), 0.0, 0.05)
    with pytest.raises(DesignError, match="forces"):
        propellant_mass(np.zeros((10, 4, 2)), 60.0, 0.05)
    with pytest.raises(DesignError, match="dt"):
        propellant_mass(np.zeros((10, 4, 3)), 60.0, 0.0)
