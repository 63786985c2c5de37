"""End-of-mission metrics (SPEC section 5).

The convex hull of the knots is SciPy's (Qhull); the rest is arithmetic.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError


def hull_volume_area(points: np.ndarray) -> tuple[float, float]:
    """Volume (m^3) and surface area (m^2) of the convex hull of (K, 3) points.

    A degenerate point set (flat, collinear) has volume 0 and, for a flat
    set, twice its planar area as surface (both faces of the sheet).
    """
    pts = np.asarray(points, dtype=float)
    try:
        hull = ConvexHull(pts)
        return float(hull.volume), float(hull.area)
    except QhullError:
        # Flat net: the hull is a planar polygon; project onto its best-fit plane.
        centred = pts - pts.mean(axis=0)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        plane = centred @ vt[:2].T
        try:
            area2d = ConvexHull(plane).volume
        except QhullError:
            area2d = 0.0
        return 0.0, 2.0 * float(area2d)


def hull_contains(points: np.ndarray, x: np.ndarray) -> bool:
    """Whether ``x`` (3,) lies inside the convex hull of ``points`` (K, 3)."""
    try:
        hull = ConvexHull(np.asarray(points, dtype=float))
    except QhullError:
        return False
    return bool(np.all(hull.equations[:, :3] @ np.asarray(x) + hull.equations[:, 3] <= 1e-9))


def capture_quality(
    knot_pos: np.ndarray, knot_mass: np.ndarray, debris_pos: np.ndarray, V_D: float, S_D: float, L_c: float
) -> tuple[float, dict]:
    """Capture Quality Index at the end of the mission.

        I_CQI = 0.1 |V_n - V_D| / V_D + 0.1 |S_n - S_D| / S_D + 0.8 |q_n| / L_c

    Args:
        knot_pos: (K, 3) knot positions, m.
        knot_mass: (K,) knot masses, kg (the net CoM is mass-weighted).
        debris_pos: (3,) debris CoM, m.
        V_D, S_D, L_c: the debris' volume, surface and CoM-to-surface distance.

    Returns:
        (I_CQI, parts) with parts V_n, S_n, q_n (distance debris CoM to net CoM)
        and inside (debris CoM within the knots' hull, a diagnostic).
    """
    V_n, S_n = hull_volume_area(knot_pos)
    com = np.average(knot_pos, axis=0, weights=knot_mass)
    q_n = float(np.linalg.norm(np.asarray(debris_pos) - com))
    cqi = 0.1 * abs(V_n - V_D) / V_D + 0.1 * abs(S_n - S_D) / S_D + 0.8 * q_n / L_c
    return float(cqi), {"V_n": V_n, "S_n": S_n, "q_n": q_n, "inside": hull_contains(knot_pos, debris_pos)}
