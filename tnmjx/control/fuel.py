"""Propellant consumption (SPEC section 4).

    m_prop = sum_i integral_0^{t_f} |F_T,i(t)| / (g_e I_sp) dt,   g_e = 9.81 m/s^2

For forces held constant over each control period (zero-order hold) the
integral is exact as a sum over ticks of |F| dt / (g_e I_sp).
"""

from __future__ import annotations

import jax
import numpy as np

from tnmjx.control._array import asfloat, namespace
from tnmjx.errors import DesignError

#: Standard gravity used for the specific impulse, m/s^2.
G_E = 9.81


def propellant_mass(forces, I_sp, dt, g_e: float = G_E):
    """Propellant mass of zero-order-hold thrust histories.

    Args:
        forces: (..., T, M, 3) thrust of M MUs over T ticks, N (ticks at or
            after t_f carry zero thrust).
        I_sp: (...) specific impulse per rollout, s, > 0.
        dt: hold period of each tick, s, > 0.
        g_e: standard gravity, m/s^2.

    Returns:
        (...) propellant mass, kg, summed over MUs and ticks.

    Raises:
        DesignError: wrong shapes, or non-positive I_sp or dt (checked when concrete).
    """
    xp = namespace(forces, I_sp)
    forces = asfloat(xp, forces)
    I_sp = asfloat(xp, I_sp)
    if forces.ndim < 3 or forces.shape[-1] != 3:
        raise DesignError("forces", f"wrong shape {forces.shape}", "(..., T, M, 3)")
    if not isinstance(I_sp, jax.core.Tracer):
        arr = np.asarray(I_sp)
        if np.any(arr <= 0) or not np.all(np.isfinite(arr)):
            raise DesignError("I_sp", "non-positive or non-finite value", "finite, > 0 s")
    if not dt > 0:
        raise DesignError("dt", f"{dt!r} must be positive", "> 0 s")
    impulse = xp.sum(xp.linalg.norm(forces, axis=-1), axis=(-2, -1)) * dt
    return impulse / (g_e * I_sp)

