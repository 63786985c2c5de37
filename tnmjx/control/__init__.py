"""MU guidance and control (SPEC section 4).

- :mod:`~tnmjx.control.aiming`: MU initial positions, aiming points, final velocities (numpy only);
- :mod:`~tnmjx.control.reference`: minimum-energy reference paths;
- :mod:`~tnmjx.control.discretize`: zero-order hold of the MU double integrator;
- :mod:`~tnmjx.control.qp`: batched box-QP solver (projected Newton) in JAX;
- :mod:`~tnmjx.control.mpc`: the batched MPC, ``init`` / ``step``;
- :mod:`~tnmjx.control.osqp_ref`: the same QP posed for osqp, the reference of the checks;
- :mod:`~tnmjx.control.fuel`: propellant mass.

The JAX-dependent names are loaded on first use, so that importing
:mod:`tnmjx.control.aiming` (as the model generator does) needs numpy only.
"""

from __future__ import annotations

import importlib

from tnmjx.control.aiming import (
    N_MU,
    MissionTargets,
    aiming_points,
    final_velocities,
    mission_targets,
    mu_initial_positions,
)

_LAZY = {
    "ReferencePath": "reference",
    "minimum_energy_path": "reference",
    "reference_state": "reference",
    "control_energy": "reference",
    "zoh_axis": "discretize",
    "zoh_double_integrator": "discretize",
    "BoxQPConfig": "qp",
    "BoxQPResult": "qp",
    "solve_box_qp": "qp",
    "MPCConfig": "mpc",
    "MPCState": "mpc",
    "init": "mpc",
    "step": "mpc",
    "step_jit": "mpc",
    "mpc_qp": "mpc",
    "horizon_reference": "mpc",
    "G_E": "fuel",
    "propellant_mass": "fuel",
}

__all__ = [
    "N_MU", "MissionTargets", "aiming_points", "final_velocities", "mission_targets", "mu_initial_positions",
    *_LAZY,
]


def __getattr__(name):
    if name in _LAZY:
        return getattr(importlib.import_module(f"tnmjx.control.{_LAZY[name]}"), name)
    raise AttributeError(f"module 'tnmjx.control' has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
