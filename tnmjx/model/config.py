"""Model-building configuration: every modelling choice of SPEC section 2.

Each field below marked **[choice]** is a decision this project made where
the study is silent (SPEC marks them the same way).  They are documented,
configurable defaults: build a :class:`ModelConfig` with other values, or
load one from TOML with :func:`ModelConfig.from_toml`, to change them.
"""

from __future__ import annotations

import dataclasses
import math
import tomllib
from pathlib import Path

from tnmjx.errors import DesignError


@dataclasses.dataclass(frozen=True, kw_only=True)
class ModelConfig:
    """How a design becomes a MuJoCo model.

    Debris (a Zenit-2 upper stage; SPEC section 2):
        debris_mass: 9000 kg.
        debris_radius: 1.95 m (diameter 3.9 m).
        debris_length: 11.0 m.
        debris_geom: ``"cylinder"`` (MuJoCo's native cylinder; the C engine
            collides spheres with it exactly) or ``"capsule"`` (same radius
            and overall length 11 m, so a cylinder of 7.1 m between two
            hemispheres; for engines whose sphere-cylinder collision is not
            exact) **[choice]**.  The CQI uses the study's V_D and S_D
            (tnmjx.sim), not the collision shape's.
        debris_inertia: principal moments (Ixx, Iyy, Izz), kg m^2, or None
            for a solid cylinder of the stated mass and size, whatever the
            collision shape **[choice: None]**.

    Chaser and main tether:
        chaser_mass: 1600 kg cube of side ``chaser_side`` = 1.5 m.
        chaser_height: initial height above the net centre, 2 m **[choice]**.
        tether_length: unstretched main-tether length, 80 m **[choice]**.
        tether_masses: number of intermediate point masses that carry the
            tether's mass, 8 **[choice]**; the tether has tether_masses + 1
            segments.  Radius and material are the net threads'.

    Net:
        knot_radius_ratio: knot collision-sphere radius as a fraction of the
            mesh length L0, 0.45 **[choice]**: the no-piercing rule of SPEC
            section 2 (collision only; mass and inertia are unchanged).
        damping_ratio: axial damping ratio zeta of every thread, 0.106;
            c = 2 zeta sqrt(k m_seg) with m_seg the segment's mass **[choice]**.
        lump_closing_mass: lump the closing thread's mass onto the perimeter
            knots, half of each segment's mass to each end **[choice: off]**;
            corner-thread mass is neglected (the MU carries m_MU + m_T).

    MUs:
        mu_radius: MU collision-sphere radius, 0.1 m **[choice]**.

    Closing mechanism:
        closing_radius: closing-thread radius, 1.0 mm **[choice]**.

    Contact (knots and MUs against the debris only; no self-contact):
        friction: Coulomb friction, 0.3 **[choice]**.
        condim: contact dimensionality, 3 (sliding friction).
        solref, solimp: MuJoCo soft-contact parameters **[choice]**.  A knot
            weighs about 20 g while the threads pressing it onto the debris
            carry hundreds of newtons, and MuJoCo's contact softness is
            mass-normalised: with MuJoCo's defaults (time constant 0.02 s,
            impedance 0.9-0.95) the draped baseline net sank 12.7 cm into the
            debris.  A 2 ms time constant (MuJoCo raises it to twice the
            time step where that is larger) with impedance 0.95-0.99 keeps
            the deepest knot penetration of the baseline capture at about
            1.2 cm (the tests require <= 2 cm).

    Thread force realisation:
        thread_force_cap: magnitude cap of the tension-only actuator force,
            N (a numerical cap far above any limit).

    Environment:
        gravity: (3,) m/s^2; zero: gravity and orbital relative dynamics
            are neglected over the 35-s mission **[choice]**.

    Numerics:
        timestep: physics step, s.  Reference fidelity needs
            dt <= 0.9 sqrt(m_knot / k) (the simulator checks it).
        integrator: MuJoCo integrator name.
    """

    debris_mass: float = 9000.0
    debris_radius: float = 1.95
    debris_length: float = 11.0
    debris_geom: str = "cylinder"
    debris_inertia: tuple[float, float, float] | None = None
    chaser_mass: float = 1600.0
    chaser_side: float = 1.5
    chaser_height: float = 2.0
    tether_length: float = 80.0
    tether_masses: int = 8
    knot_radius_ratio: float = 0.45
    damping_ratio: float = 0.106
    lump_closing_mass: bool = False
    mu_radius: float = 0.1
    closing_radius: float = 1.0e-3
    friction: float = 0.3
    condim: int = 3
    solref: tuple[float, float] = (0.002, 1.0)
    solimp: tuple[float, float, float, float, float] = (0.95, 0.99, 0.001, 0.5, 2.0)
    thread_force_cap: float = 1.0e9
    gravity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    timestep: float = 4.0e-4
    integrator: str = "Euler"

    def __post_init__(self):
        positive = (
            "debris_mass", "debris_radius", "debris_length", "chaser_mass", "chaser_side",
            "chaser_height", "tether_length", "knot_radius_ratio", "mu_radius", "closing_radius",
            "thread_force_cap", "timestep",
        )
        for name in positive:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value <= 0:
                raise DesignError(name, f"value {value!r} must be a finite positive number", "> 0")
        if not 0 <= self.damping_ratio < 10 or not math.isfinite(self.damping_ratio):
            raise DesignError("damping_ratio", f"value {self.damping_ratio!r} out of range", "[0, 10)")
        if not 0 <= self.friction <= 10:
            raise DesignError("friction", f"value {self.friction!r} out of range", "[0, 10]")
        if self.debris_geom not in ("cylinder", "capsule"):
            raise DesignError("debris_geom", f"unknown geometry {self.debris_geom!r}", "'cylinder' or 'capsule'")
        if self.debris_geom == "capsule" and self.debris_length <= 2 * self.debris_radius:
            raise DesignError("debris_length", "a capsule needs length > 2 radius", f"> {2 * self.debris_radius} m")
        if isinstance(self.tether_masses, bool) or not isinstance(self.tether_masses, int) or self.tether_masses < 1:
            raise DesignError("tether_masses", f"value {self.tether_masses!r} must be an integer >= 1", ">= 1")
        if self.condim not in (1, 3, 4, 6):
            raise DesignError("condim", f"value {self.condim!r}", "1, 3, 4 or 6")
        if self.knot_radius_ratio >= 0.5:
            raise DesignError("knot_radius_ratio", "neighbouring knot spheres would overlap", "(0, 0.5)")
        if self.integrator not in ("Euler", "RK4", "implicit", "implicitfast"):
            raise DesignError(
                "integrator", f"unknown integrator {self.integrator!r}", "Euler, RK4, implicit, implicitfast"
            )
        if self.debris_inertia is not None:
            inertia = tuple(float(v) for v in self.debris_inertia)
            if len(inertia) != 3 or not all(math.isfinite(v) and v > 0 for v in inertia):
                raise DesignError("debris_inertia", f"{self.debris_inertia!r}", "3 finite positive moments, kg m^2")
            object.__setattr__(self, "debris_inertia", inertia)
        gravity = tuple(float(v) for v in self.gravity)
        if len(gravity) != 3 or not all(math.isfinite(v) for v in gravity):
            raise DesignError("gravity", f"{self.gravity!r}", "3 finite values, m/s^2")
        object.__setattr__(self, "gravity", gravity)
        object.__setattr__(self, "solref", tuple(float(v) for v in self.solref))
        object.__setattr__(self, "solimp", tuple(float(v) for v in self.solimp))
        if len(self.solref) != 2:
            raise DesignError("solref", f"{len(self.solref)} values", "2 values")
        if len(self.solimp) != 5:
            raise DesignError("solimp", f"{len(self.solimp)} values", "5 values")

    @property
    def tether_segment_length(self) -> float:
        """Unstretched length of one main-tether segment, m."""
        return self.tether_length / (self.tether_masses + 1)

    def replace(self, **changes) -> ModelConfig:
        return dataclasses.replace(self, **changes)

    @classmethod
    def from_dict(cls, data: dict) -> ModelConfig:
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise DesignError(sorted(unknown)[0], "unknown model-config field", ", ".join(sorted(known)))
        return cls(**data)

    @classmethod
    def from_toml(cls, path: str | Path) -> ModelConfig:
        """Load from a TOML file with a ``[model]`` table (or top-level keys)."""
        try:
            data = tomllib.loads(Path(path).read_text())
        except (OSError, tomllib.TOMLDecodeError) as exc:
            raise DesignError("model config", f"cannot read {path}: {exc}") from None
        return cls.from_dict(data.get("model", data))
