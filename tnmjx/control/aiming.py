"""MU initial positions, aiming points and final velocities (SPEC sections 2 and 4).

numpy only (no JAX).  The MU start positions are the model generator's
(:func:`tnmjx.model.params.mu_initial_positions`, one source for both), with
input checks added here.  Everything is batched over leading dimensions, so a
batch of designs is one call.

MU order and corners (SPEC section 2): MU 1 at corner knot (0, 0), MU 2 at
(N_k-1, 0), MU 3 at (0, N_k-1), MU 4 at (N_k-1, N_k-1); each MU starts L_ct
beyond its corner along the net's outward diagonal, at rest.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from tnmjx.errors import DesignError
from tnmjx.model import params as model_params

#: Number of MUs.
N_MU = 4

#: Sign of the aiming offset per MU along i and j: (-1)^i and (-1)^floor((i+1)/2), i = 1..4.
AIM_SIGNS = np.array([[(-1.0) ** i, (-1.0) ** ((i + 1) // 2)] for i in range(1, N_MU + 1)])

#: Aiming-point half-spacing (12 m) and depth beyond the debris CoM (5 m), SPEC section 4.
AIM_SPACING = 12.0
AIM_DEPTH = 5.0


def _finite(name, x) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=float)
    except (TypeError, ValueError) as exc:
        raise DesignError(name, f"not numeric ({exc})", "finite numbers") from None
    if not np.all(np.isfinite(arr)):
        raise DesignError(name, "non-finite value", "finite numbers")
    return arr


def _positive(name, x) -> np.ndarray:
    arr = _finite(name, x)
    if np.any(arr <= 0):
        raise DesignError(name, f"non-positive value {arr.min():g}", "> 0")
    return arr


def mu_initial_positions(L_net, L_ct) -> np.ndarray:
    """:func:`tnmjx.model.params.mu_initial_positions`, (..., 4, 3) m, with its inputs checked.

    Raises:
        DesignError: a non-finite or non-positive L_net or L_ct.
    """
    return model_params.mu_initial_positions(_positive("L_net", L_net), _positive("L_ct", L_ct))


def aiming_points(r_D, dx, dy) -> np.ndarray:
    """Aiming points r_final,i around the debris (SPEC section 4).

    x_nom,i = x_D + 12 (-1)^i, y_nom,i = y_D + 12 (-1)^floor((i+1)/2) (the
    study writes "x_nom" twice; the second formula is y), z = z_D - 5.

    Args:
        r_D: (..., 3) debris CoM, m.
        dx, dy: (..., 4) aiming offsets along i and j, m.

    Returns:
        (..., 4, 3) aiming points, m.
    """
    r_D = _finite("r_D", r_D)
    dx = _finite("dx", dx)
    dy = _finite("dy", dy)
    if r_D.shape[-1:] != (3,):
        raise DesignError("r_D", f"wrong shape {r_D.shape}", "(..., 3)")
    for name, a in (("dx", dx), ("dy", dy)):
        if a.shape[-1:] != (N_MU,):
            raise DesignError(name, f"wrong shape {a.shape}", f"(..., {N_MU}), one per MU")
    x = r_D[..., None, 0] + AIM_SPACING * AIM_SIGNS[:, 0] + dx
    y = r_D[..., None, 1] + AIM_SPACING * AIM_SIGNS[:, 1] + dy
    z = np.broadcast_to(r_D[..., None, 2] - AIM_DEPTH, x.shape)
    return np.stack(np.broadcast_arrays(x, y, z), axis=-1)


def final_velocities(r_0, r_final, v, t_f) -> np.ndarray:
    """Final velocities v_final,i = (|r_final - r_0| / t_f + v_i) unit(r_final - r_0).

    Args:
        r_0: (..., 4, 3) initial MU positions, m.
        r_final: (..., 4, 3) aiming points, m.
        v: (..., 4) final-speed offsets, m/s.
        t_f: end of the reference path, s (scalar or (...)).

    Returns:
        (..., 4, 3) final velocities, m/s.

    Raises:
        DesignError: for t_f <= 0 or an aiming point equal to the start.
    """
    r_0 = _finite("r_0", r_0)
    r_final = _finite("r_final", r_final)
    v = _finite("v", v)
    t_f = _positive("t_f", t_f)
    delta = r_final - r_0
    dist = np.linalg.norm(delta, axis=-1)
    if np.any(dist == 0):
        raise DesignError("r_final", "an aiming point coincides with the MU's start", "r_final != r_0")
    speed = dist / np.asarray(t_f)[..., None] + v
    return speed[..., None] * delta / dist[..., None]


class MissionTargets(NamedTuple):
    """Boundary states of the four MUs' reference paths, batched over designs.

    Attributes:
        r_0: (..., 4, 3) initial positions, m.
        v_0: (..., 4, 3) initial velocities (zero), m/s.
        r_final: (..., 4, 3) aiming points, m.
        v_final: (..., 4, 3) final velocities, m/s.
        mass: (...) MU mass m_MU + m_T, kg.
        F_max: (...) thruster force limit, N.
        I_sp: (...) specific impulse, s.
    """

    r_0: np.ndarray
    v_0: np.ndarray
    r_final: np.ndarray
    v_final: np.ndarray
    mass: np.ndarray
    F_max: np.ndarray
    I_sp: np.ndarray


def mission_targets(designs, scenario, timeline) -> MissionTargets:
    """Boundary states, mass and thruster data for a design or a sequence of designs.

    Args:
        designs: a :class:`tnmjx.design.Design` (batch shape ()) or a
            sequence of them (batch shape (D,)).
        scenario: a :class:`tnmjx.design.Scenario` (its r_D is used).
        timeline: a :class:`tnmjx.design.Timeline` (its t_f is used).

    Returns:
        A :class:`MissionTargets` with the batch shape of ``designs``.
    """
    from tnmjx.design import Design

    single = isinstance(designs, Design)
    batch = [designs] if single else list(designs)
    if not batch or not all(isinstance(d, Design) for d in batch):
        raise DesignError("designs", "expected a Design or a non-empty sequence of Designs")
    dx = np.stack([d.dx for d in batch])
    dy = np.stack([d.dy for d in batch])
    v = np.stack([d.v for d in batch])
    L_net = np.array([d["L_net"] for d in batch])
    L_ct = np.array([d["L_ct"] for d in batch])
    mass = np.array([d["m_MU"] + d.thruster.m_T for d in batch])
    F_max = np.array([d.thruster.F_max for d in batch])
    I_sp = np.array([d.thruster.I_sp for d in batch])
    r_0 = mu_initial_positions(L_net, L_ct)
    r_final = aiming_points(np.asarray(scenario.r_D)[None], dx, dy)
    v_final = final_velocities(r_0, r_final, v, timeline.t_f)
    out = MissionTargets(r_0, np.zeros_like(r_0), r_final, v_final, mass, F_max, I_sp)
    return MissionTargets(*(a[0] for a in out)) if single else out
