"""The minimum-energy reference path (SPEC section 4): boundary states and optimality."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from tnmjx.control import control_energy, minimum_energy_path, reference_state
from tnmjx.errors import DesignError

T = 25.0


def _random_boundaries(seed, shape=(7, 4)):
    rng = np.random.default_rng(seed)
    r0 = rng.normal(size=shape + (3,)) * 10
    v0 = rng.normal(size=shape + (3,))
    rf = r0 + rng.normal(size=shape + (3,)) * 50
    vf = rng.normal(size=shape + (3,)) * 3
    return r0, v0, rf, vf


def test_boundary_states_numpy_and_jax():
    r0, v0, rf, vf = _random_boundaries(0)
    for xp in (np, jnp):
        path = minimum_energy_path(*(xp.asarray(a) for a in (r0, v0, rf, vf)), T)
        r, v, _ = reference_state(path, 0.0)
        np.testing.assert_allclose(r, r0, rtol=0, atol=1e-9)
        np.testing.assert_allclose(v, v0, rtol=0, atol=1e-9)
        r, v, _ = reference_state(path, T)
        np.testing.assert_allclose(r, rf, rtol=0, atol=1e-9)
        np.testing.assert_allclose(v, vf, rtol=0, atol=1e-9)


def test_per_rollout_end_times_and_time_grid():
    r0, v0, rf, vf = _random_boundaries(1, shape=(3,))
    t_f = np.array([10.0, 20.0, 25.0])
    path = minimum_energy_path(r0, v0, rf, vf, t_f)
    r, v, _ = reference_state(path, t_f)
    np.testing.assert_allclose(r, rf, atol=1e-9)
    np.testing.assert_allclose(v, vf, atol=1e-9)
    grid = np.linspace(0, 30, 61)[:, None]
    r, v, a = reference_state(path, grid)
    assert r.shape == v.shape == a.shape == (61, 3, 3)


def test_velocity_and_acceleration_are_derivatives():
    r0, v0, rf, vf = _random_boundaries(2)
    path = minimum_energy_path(r0, v0, rf, vf, T)
    t, h = 7.3, 1e-4
    rp, vp, _ = reference_state(path, t + h)
    rm, vm, _ = reference_state(path, t - h)
    _, v, a = reference_state(path, t)
    np.testing.assert_allclose((rp - rm) / (2 * h), v, atol=1e-6)
    np.testing.assert_allclose((vp - vm) / (2 * h), a, atol=1e-6)


def test_straight_line_after_t_f():
    r0, v0, rf, vf = _random_boundaries(3)
    path = minimum_energy_path(r0, v0, rf, vf, T)
    r, v, a = reference_state(path, T + 2.0)
    np.testing.assert_allclose(r, rf + 2.0 * vf, atol=1e-9)
    np.testing.assert_allclose(v, vf, atol=1e-12)
    np.testing.assert_array_equal(a, 0.0)


def _energy_quadrature(accel_fn, n=64):
    # Gauss-Legendre on [0, T]: exact for the polynomial integrands used here (degree < 2n).
    x, w = np.polynomial.legendre.leggauss(n)
    t = 0.5 * T * (x + 1)
    acc = accel_fn(t)
    return 0.5 * T * np.sum(w * np.sum(acc**2, axis=-1), axis=-1)


def test_minimum_energy_against_admissible_perturbations():
    """Any perturbation vanishing with its derivative at both ends raises the integral of |u|^2."""
    r0, v0, rf, vf = _random_boundaries(4, shape=(1,))
    mass = 2.37
    path = minimum_energy_path(r0, v0, rf, vf, T)

    def ref_accel(t):
        return reference_state(path, t[:, None])[2][:, 0].T[None]  # (1, 3, n)

    J0 = mass**2 * _energy_quadrature(lambda t: np.moveaxis(ref_accel(t), 1, -1))[0]
    np.testing.assert_allclose(J0, control_energy(path, mass)[0], rtol=1e-12)
    rng = np.random.default_rng(5)
    for _ in range(50):
        # delta(t) = t^2 (T - t)^2 p(t), p a random cubic per axis: zero value and slope at 0 and T.
        coef = rng.normal(size=(4, 3)) * 10.0 ** rng.uniform(-4, 0)
        tt = np.polynomial.Polynomial([0, 0, 1]) * np.polynomial.Polynomial([T, -1]) ** 2
        deltas = [tt * np.polynomial.Polynomial(coef[:, k]) for k in range(3)]
        for d in deltas:
            assert abs(d(0.0)) < 1e-12 and abs(d(T)) < 1e-6 * max(1, abs(d.coef).max())
        def accel(t, deltas=deltas):
            base = np.moveaxis(ref_accel(t), 1, -1)[0]
            return base + np.stack([d.deriv(2)(t) for d in deltas], axis=-1)
        J = mass**2 * _energy_quadrature(accel)
        assert J > J0
        # Optimality: the cross term vanishes, so the increase is exactly the perturbation's own energy.
        dJ = mass**2 * _energy_quadrature(lambda t, deltas=deltas: np.stack([d.deriv(2)(t) for d in deltas], -1))
        np.testing.assert_allclose(J - J0, dJ, rtol=1e-6, atol=1e-9 * J0)


def test_jittable():
    r0, v0, rf, vf = _random_boundaries(6)

    @jax.jit
    def f(r0, v0, rf, vf, t):
        return reference_state(minimum_energy_path(r0, v0, rf, vf, T), t)

    out = f(r0, v0, rf, vf, 3.0)
    ref = reference_state(minimum_energy_path(r0, v0, rf, vf, T), 3.0)
    for a, b in zip(out, ref, strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-13, atol=1e-12)


def test_bad_inputs():
    r0, v0, rf, vf = _random_boundaries(7, shape=(1,))
    for bad in (0.0, -1.0, np.nan):
        with pytest.raises(DesignError, match="t_f"):
            minimum_energy_path(r0, v0, rf, vf, bad)
    with pytest.raises(DesignError, match="r_final"):
        minimum_energy_path(r0, v0, rf * np.nan, vf, T)
    with pytest.raises(DesignError, match="v_0"):
        minimum_energy_path(r0, v0[..., :2], rf, vf, T)


def test_cubic_continuation():
    r0, v0, rf, vf = _random_boundaries(8)
    path = minimum_energy_path(r0, v0, rf, vf, T)
    r, v, a = reference_state(path, T + 1.0, beyond="cubic")
    c = path.coeffs
    t = T + 1.0
    np.testing.assert_allclose(r, c[..., 0, :] + c[..., 1, :] * t + c[..., 2, :] * t**2 + c[..., 3, :] * t**3)
    # v and a are the derivatives of r past t_f (central differences, exact for a cubic up to roundoff)
    h = 1e-3
    rp, vp, _ = reference_state(path, t + h, beyond="cubic")
    rm, vm, _ = reference_state(path, t - h, beyond="cubic")
    np.testing.assert_allclose(v, (rp - rm) / (2 * h), rtol=1e-6, atol=1e-8)
    np.testing.assert_allclose(a, (vp - vm) / (2 * h), rtol=1e-6, atol=1e-8)
    # continuous through t_f, where it meets the end state; the coast continuation has a = 0 there instead
    for dt in (-1e-7, 1e-7):
        r_t, v_t, _ = reference_state(path, T + dt, beyond="cubic")
        np.testing.assert_allclose(r_t, rf, atol=1e-5)
        np.testing.assert_allclose(v_t, vf, atol=1e-5)
    _, _, a_coast = reference_state(path, t, beyond="coast")
    np.testing.assert_array_equal(a_coast, 0.0)
    assert np.abs(a).max() > 1e-3  # the cubic goes on accelerating
    with pytest.raises(DesignError, match="beyond"):
        reference_state(path, 1.0, beyond="hold")
