"""Mission and fidelity settings of the capture simulator (SPEC sections 2, 3 and 5).

Every **[choice]** of SPEC that concerns the mission (winch, locking, time
step) is a documented field here, so a study changes it from a config.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

from tnmjx.design import Timeline
from tnmjx.errors import DesignError


def _positive(obj, names):
    for name in names:
        value = getattr(obj, name)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
            raise DesignError(name, f"value {value!r} must be a finite positive number", "> 0")


@dataclasses.dataclass(frozen=True, kw_only=True)
class MissionConfig:
    """The capture mission.

    Attributes:
        timeline: thrust on [0, t_f), closing from t_close, metrics at t_end.
        T_stall: winch stall tension, N **[choice]**; a segment whose tension
            (spring plus damping) is at or above it is held, and its tension
            is capped there.
        T_stroke: reel-in time scale, s **[choice]**: every segment's
            unstretched length shrinks at reel_fraction * L_init / T_stroke.
        reel_fraction: see T_stroke (0.8).
        reel_floor: the unstretched length stops at reel_floor * L_init (0.05).
        lock_fraction: a segment locks the first time its actual length is
            at most lock_fraction * L_init (0.25) **[choice]**.
        V_D, S_D, L_c: the study's debris volume (m^3), surface (m^2) and
            minimum CoM-to-surface distance (m) in the CQI.
        tension_safety_factor: a thread fails when its tension exceeds
            sigma_ult pi r^2 / tension_safety_factor; 1 **[choice: the fibre's
            ultimate strength, no safety factor]**.
        cqi_success: success needs I_CQI <= this (2.5) and all 12 locked.
        failed_cqi: I_CQI reported for a tension (or numerical) failure (50).
    """

    timeline: Timeline = dataclasses.field(default_factory=Timeline)
    T_stall: float = 200.0
    T_stroke: float = 8.0
    reel_fraction: float = 0.8
    reel_floor: float = 0.05
    lock_fraction: float = 0.25
    V_D: float = 125.3
    S_D: float = 159.9
    L_c: float = 1.95
    tension_safety_factor: float = 1.0
    cqi_success: float = 2.5
    failed_cqi: float = 50.0

    def __post_init__(self):
        if not isinstance(self.timeline, Timeline):
            raise DesignError("timeline", f"expected a Timeline, got {type(self.timeline).__name__}")
        _positive(self, ("T_stall", "T_stroke", "reel_fraction", "reel_floor", "lock_fraction", "V_D", "S_D", "L_c",
                         "tension_safety_factor", "cqi_success", "failed_cqi"))
        for name in ("reel_fraction", "reel_floor", "lock_fraction"):
            if getattr(self, name) >= 1:
                raise DesignError(name, f"value {getattr(self, name)!r} must be below 1", "(0, 1)")

    @property
    def reel_rate(self) -> float:
        """Reel-in rate as a fraction of L_init per second."""
        return self.reel_fraction / self.T_stroke

    def shortened(self, t_end: float) -> MissionConfig:
        """The same mission ending at ``t_end`` (thrust and closing clipped to it); for tests."""
        tl = self.timeline
        t_f, t_close = min(tl.t_f, t_end), min(tl.t_close, t_end)
        return dataclasses.replace(self, timeline=Timeline(t_f=t_f, t_close=t_close, t_end=t_end,
                                                           dt_control=tl.dt_control))


@dataclasses.dataclass(frozen=True, kw_only=True)
class Fidelity:
    """How faithfully the threads are integrated.

    Attributes:
        name: a label stored with every result.
        stiffness_scale: multiplier on every thread's stiffness (damping
            follows as its square root, keeping the damping ratio).
            1 is the real stiffness E pi r^2 / L0.
        timestep: physics step, s; ``None`` picks the explicit stability
            bound of the stiffest node (see :func:`stable_timestep`) times
            ``dt_safety``.  Either way the step is rounded down so that a
            control period is a whole number of steps.
        dt_safety: safety factor on the stability bound.
        integrator: MuJoCo integrator name.  The implicit ones do not lift the
            step limit of the threads: MuJoCo keeps only the blocks of the
            velocity derivative (qDeriv) that lie within one kinematic tree
            (``MjModel.nD``; two knots joined by a thread give 3 entries a
            row, none across), so the knot-to-knot coupling of a thread's
            damping stays explicit, and stiffness is never implicit.
    """

    name: str = "reference"
    stiffness_scale: float = 1.0
    timestep: float | None = None
    dt_safety: float = 0.9
    integrator: str = "Euler"

    def __post_init__(self):
        _positive(self, ("stiffness_scale", "dt_safety"))
        if self.timestep is not None:
            _positive(self, ("timestep",))
        if self.integrator not in ("Euler", "RK4", "implicit", "implicitfast"):
            raise DesignError("integrator", f"unknown integrator {self.integrator!r}",
                              "Euler, RK4, implicit, implicitfast")

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


#: Real thread stiffness at the stability-bound time step.
REFERENCE = Fidelity()

#: The fast setting validated against REFERENCE by benchmarks/fidelity.py (see its committed table):
#: threads at a tenth of their stiffness (damping ratio kept), at the stability-bound step of that stiffness.
PRODUCTION = Fidelity(name="production", stiffness_scale=0.1)

FIDELITIES = {"reference": REFERENCE, "production": PRODUCTION}


def load_config(path: str | Path) -> tuple[MissionConfig, Fidelity]:
    """Read ``[mission]`` (with an optional ``[mission.timeline]``) and ``[fidelity]`` tables from TOML."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise DesignError("config", f"cannot read {path}: {exc}") from None
    mission = dict(data.get("mission", {}))
    if "timeline" in mission:
        mission["timeline"] = Timeline(**mission["timeline"])
    known = {f.name for f in dataclasses.fields(MissionConfig)}
    for key in mission:
        if key not in known:
            raise DesignError(key, "unknown mission field", ", ".join(sorted(known)))
    fid = data.get("fidelity", {})
    known = {f.name for f in dataclasses.fields(Fidelity)}
    for key in fid:
        if key not in known:
            raise DesignError(key, "unknown fidelity field", ", ".join(sorted(known)))
    return MissionConfig(**mission), Fidelity(**fid)
