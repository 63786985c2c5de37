"""The debris scenario and the mission timeline (SPEC sections 1 and 3)."""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial.transform import Rotation

from tnmjx.errors import DesignError


def _vec3(name: str, value) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    if arr.shape != (3,):
        raise DesignError(name, f"wrong shape {arr.shape}", "3 values")
    if not np.all(np.isfinite(arr)):
        raise DesignError(name, f"non-finite value in {arr.tolist()}", "finite numbers")
    return tuple(float(v) for v in arr)


@dataclasses.dataclass(frozen=True)
class Scenario:
    """The debris' initial state relative to the inertial frame O.

    Attributes:
        r_D: debris CoM position, (3,) m.
        euler_deg: 3-2-1 Euler angles (phi_x, phi_y, phi_z), deg: the
            rotation of D with respect to O, R_OD = Rz(phi_z) Ry(phi_y)
            Rx(phi_x) **[choice of reading, SPEC section 1]**.
        omega_deg: angular velocity expressed in D, (3,) deg/s.
        v_D: linear velocity, (3,) m/s.
    """

    r_D: tuple[float, float, float] = (9.0, 9.0, -60.0)
    euler_deg: tuple[float, float, float] = (60.0, 40.0, 0.0)
    omega_deg: tuple[float, float, float] = (10.0, 30.0, 10.0)
    v_D: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self):
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _vec3(f.name, getattr(self, f.name)))

    @property
    def rotation(self) -> np.ndarray:
        """R_OD, (3, 3): columns are dx, dy, dz expressed in O."""
        phi_x, phi_y, phi_z = self.euler_deg
        # Intrinsic z-y-x: first about z, then the new y, then the new x.
        return Rotation.from_euler("ZYX", [phi_z, phi_y, phi_x], degrees=True).as_matrix()

    @property
    def quat_wxyz(self) -> np.ndarray:
        """Orientation of D in O as a MuJoCo quaternion (w, x, y, z), (4,)."""
        x, y, z, w = Rotation.from_matrix(self.rotation).as_quat()
        return np.array([w, x, y, z])

    @property
    def omega_rad(self) -> np.ndarray:
        """Angular velocity in D, rad/s, (3,)."""
        return np.deg2rad(np.array(self.omega_deg))

    def to_dict(self) -> dict:
        return {f.name: list(getattr(self, f.name)) for f in dataclasses.fields(self)}

    @classmethod
    def from_dict(cls, data: dict) -> Scenario:
        unknown = set(data) - {f.name for f in dataclasses.fields(cls)}
        if unknown:
            raise DesignError(sorted(unknown)[0], "unknown scenario field", "r_D, euler_deg, omega_deg, v_D")
        return cls(**data)


def reference_scenario() -> Scenario:
    """The study's single scenario (SPEC section 1)."""
    return Scenario()


@dataclasses.dataclass(frozen=True)
class Timeline:
    """Mission timeline, s (SPEC section 3).

    Attributes:
        t_f: thrust cut-off and end of the reference path.
        t_close: start of the closing reel-in.
        t_end: end of the mission, when the metrics are taken.
        dt_control: control period (MPC at 20 Hz).
    """

    t_f: float = 25.0
    t_close: float = 25.0
    t_end: float = 35.0
    dt_control: float = 0.05

    def __post_init__(self):
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not np.isfinite(value) or value <= 0:
                raise DesignError(f.name, f"value {value!r} must be finite and positive", "> 0 s")
        if not self.t_f <= self.t_end:
            raise DesignError("t_f", f"{self.t_f} exceeds t_end = {self.t_end}", f"(0, {self.t_end}] s")
        if not self.t_close <= self.t_end:
            raise DesignError("t_close", f"{self.t_close} exceeds t_end = {self.t_end}", f"(0, {self.t_end}] s")
