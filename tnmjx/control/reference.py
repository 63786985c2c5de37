"""Minimum-energy reference paths of the MU double integrator (SPEC section 4).

For each MU and axis, the path from (r_0, v_0) at t = 0 to (r_f, v_f) at
t_f minimising the integral of |u|^2 (u = m a) is the cubic

    r(t) = r_0 + v_0 t + c_2 t^2 + c_3 t^3,
    c_2 = (3 D - t_f E) / t_f^2,    c_3 = (t_f E - 2 D) / t_f^3,
    D = r_f - r_0 - v_0 t_f,        E = v_f - v_0

(the Euler-Lagrange equation of the integral gives r'''' = 0; the four
boundary conditions fix the four coefficients).

**After t_f** (a [choice], selected per call): ``beyond="coast"`` (the
default) continues on the straight line at v_final with zero acceleration,
where an ideal MU coasting from the target state is; ``beyond="cubic"``
extends the polynomial.  The MPC uses ``"cubic"`` for the part of its
horizon past t_f (see :class:`tnmjx.control.mpc.MPCConfig`): the
straight line has an acceleration step at t_f that the controller
previews and eases off for, ending 1.4 cm/s off v_final, against 0.2 mm/s
with the cubic (reference mission, 2.37 kg MU, no net).

The functions take numpy or JAX arrays (see ``_array``); the MPC evaluates
them inside its jitted step.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import numpy as np

from tnmjx.control._array import asfloat, namespace
from tnmjx.errors import DesignError


class ReferencePath(NamedTuple):
    """Cubic reference paths, one per leading index (e.g. (B, 4) rollouts x MUs).

    Attributes:
        coeffs: (..., 4, 3) polynomial coefficients, row k multiplies t^k
            (units m / s^k).
        t_f: (...) end time of the cubic, s.
        r_final: (..., 3) position at t_f, m.
        v_final: (..., 3) velocity at t_f, m/s.
    """

    coeffs: object
    t_f: object
    r_final: object
    v_final: object


def minimum_energy_path(r_0, v_0, r_final, v_final, t_f) -> ReferencePath:
    """The minimum-energy cubic from (r_0, v_0) at t = 0 to (r_final, v_final) at t_f.

    Args:
        r_0, v_0, r_final, v_final: (..., 3) boundary states, m and m/s
            (broadcast against each other).
        t_f: (...) or scalar end time, s, > 0.

    Returns:
        A :class:`ReferencePath` with the broadcast batch shape.

    Raises:
        DesignError: t_f <= 0 or non-finite boundary data (checked outside a trace).
    """
    names = ("r_0", "v_0", "r_final", "v_final", "t_f")
    for name, value in zip(names, (r_0, v_0, r_final, v_final, t_f), strict=True):
        if not isinstance(value, jax.core.Tracer):
            arr = np.asarray(value, dtype=float)
            if not np.all(np.isfinite(arr)):
                raise DesignError(name, "non-finite value", "finite numbers")
            if name == "t_f" and np.any(arr <= 0):
                raise DesignError(name, f"non-positive duration {arr.min():g}", "> 0 s")
            if name != "t_f" and arr.shape[-1:] != (3,):
                raise DesignError(name, f"wrong shape {arr.shape}", "(..., 3)")
    xp = namespace(r_0, v_0, r_final, v_final, t_f)
    r_0, v_0, r_final, v_final = (asfloat(xp, a) for a in (r_0, v_0, r_final, v_final))
    r_0, v_0, r_final, v_final = xp.broadcast_arrays(r_0, v_0, r_final, v_final)
    T = xp.broadcast_to(asfloat(xp, t_f), r_0.shape[:-1])
    Tc = T[..., None]
    D = r_final - r_0 - v_0 * Tc
    E = v_final - v_0
    c2 = (3.0 * D - Tc * E) / Tc**2
    c3 = (Tc * E - 2.0 * D) / Tc**3
    return ReferencePath(xp.stack([r_0, v_0, c2, c3], axis=-2), T, r_final, v_final)


def reference_state(path: ReferencePath, t, *, beyond: str = "coast"):
    """Position, velocity and acceleration of the reference at time(s) t.

    Args:
        path: a :class:`ReferencePath` of batch shape S.
        t: time(s), s, broadcastable against S (e.g. scalar, S, or
            (K,) + (1,) * len(S) for a time grid).
        beyond: after t_f, ``"coast"`` (straight line at v_final) or
            ``"cubic"`` (the polynomial extended).

    Returns:
        r, v, a: each broadcast(t, S) + (3,), in m, m/s, m/s^2.  The
        reference control force is ``mass * a``.
    """
    if beyond not in ("coast", "cubic"):
        raise DesignError("beyond", f"unknown continuation {beyond!r}", "'coast' or 'cubic'")
    xp = namespace(path.coeffs, t)
    t = asfloat(xp, t)
    c = path.coeffs
    T = path.t_f
    shape = xp.broadcast_shapes(xp.shape(t), xp.shape(T))
    t = xp.broadcast_to(t, shape)[..., None]
    T = xp.broadcast_to(T, shape)[..., None]
    c0, c1, c2, c3 = c[..., 0, :], c[..., 1, :], c[..., 2, :], c[..., 3, :]
    tc = t if beyond == "cubic" else xp.minimum(t, T)
    r = c0 + tc * (c1 + tc * (c2 + tc * c3))
    v = c1 + tc * (2.0 * c2 + 3.0 * tc * c3)
    a = 2.0 * c2 + 6.0 * tc * c3
    if beyond == "cubic":
        return r, v, a
    after = t > T
    r = xp.where(after, path.r_final + (t - T) * path.v_final, r)
    v = xp.where(after, path.v_final + 0.0 * t, v)
    a = xp.where(after, 0.0 * a, a)
    return r, v, a


def control_energy(path: ReferencePath, mass=1.0):
    """Closed-form integral over [0, t_f] of |m a(t)|^2 of the reference, N^2 s.

    With a(t) = 2 c_2 + 6 c_3 t per axis: the integral of a^2 is
    4 c_2^2 T + 12 c_2 c_3 T^2 + 12 c_3^2 T^3.

    Args:
        path: batch shape S.
        mass: (...) broadcastable to S, kg.

    Returns:
        (S) energies.
    """
    xp = namespace(path.coeffs, mass)
    c2, c3 = path.coeffs[..., 2, :], path.coeffs[..., 3, :]
    T = path.t_f[..., None]
    per_axis = 4.0 * c2**2 * T + 12.0 * c2 * c3 * T**2 + 12.0 * c3**2 * T**3
    return asfloat(xp, mass) ** 2 * xp.sum(per_axis, axis=-1)
