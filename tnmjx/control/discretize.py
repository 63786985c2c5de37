"""Zero-order-hold discretisation of the MU model (SPEC section 4).

The reference MU model is a double integrator of mass m, state
x = [r; v] (6,) and input the thrust u (3,) N:

    x' = [[0, I], [0, 0]] x + [[0], [I / m]] u.

Under a zero-order hold of period dt its exact discretisation is

    A = [[I, dt I], [0, I]],    B = [[dt^2 / (2 m) I], [dt / m I]],

written here in closed form (python-control's ``c2d(..., method='zoh')``
computes the same matrices through a matrix exponential; the tests check
the two agree to 1e-12).  The axes decouple: :func:`zoh_axis` gives the
per-axis (2, 2) and (2,) blocks the MPC works with.
"""

from __future__ import annotations

from tnmjx.control._array import asfloat, namespace


def zoh_axis(mass, dt):
    """Per-axis zero-order-hold matrices of the double integrator.

    Args:
        mass: (...) MU mass, kg.
        dt: hold period, s (scalar).

    Returns:
        a: (2, 2) state matrix for (position, velocity) of one axis;
        b: (..., 2) input vector, m/N and m/(s N).
    """
    xp = namespace(mass)
    m = asfloat(xp, mass)
    a = xp.asarray([[1.0, dt], [0.0, 1.0]], dtype=m.dtype)
    b = xp.stack([0.5 * dt**2 / m, dt / m], axis=-1)
    return a, b


def zoh_double_integrator(mass, dt):
    """Full zero-order-hold (A, B) of the MU double integrator, state [r; v].

    Args:
        mass: (...) MU mass, kg.
        dt: hold period, s (scalar).

    Returns:
        A: (..., 6, 6), dimensionless / s;
        B: (..., 6, 3), s^2/kg and s/kg.
    """
    xp = namespace(mass)
    m = asfloat(xp, mass)
    eye = xp.eye(3, dtype=m.dtype)
    zero = xp.zeros((3, 3), dtype=m.dtype)
    A = xp.block([[eye, dt * eye], [zero, eye]])
    A = xp.broadcast_to(A, m.shape + (6, 6))
    B = xp.concatenate(
        [(0.5 * dt**2 / m)[..., None, None] * eye, (dt / m)[..., None, None] * eye], axis=-2
    )
    return A, B
