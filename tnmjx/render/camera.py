"""Camera framing of a capture: a free camera that keeps the debris and the whole net in view.

Written by hand (MuJoCo's default free camera frames the model's static
extent, which includes the chaser and the 80 m main tether).  For a fixed
view direction (azimuth, elevation), the points to frame at every frame are
the knots, the MUs and the eight corners of the debris geom's bounding box.
With the camera axes right r, up u and forward f, a point p seen from a
camera at lookat - d f is inside the view when

    |(p - lookat) . r| <= (d + (p - lookat) . f) tan(fov_x / 2),
    |(p - lookat) . u| <= (d + (p - lookat) . f) tan(fov_y / 2),

so the look-at point is the centre of the points' box in camera axes and d
is the smallest distance that satisfies both for every point, with the
half-angles' tangents divided by ``margin``.  Image rows kept for text
(``reserve``, fractions of the height at the top and bottom) shrink fov_y to
the free band, and the look-at point moves along u so that the box's centre
lands in the middle of that band.  The chaser and the main tether are not
framed: they may leave the image.

``framing="track"`` smooths the per-frame cameras over ``smooth_s``: the
look-at point by a moving average, the distance by a moving maximum followed
by a moving average of half its window, which is never below any distance in
the window, so smoothing never crops a framed point at the look-at point it
was computed for.  ``framing="fixed"`` is one camera that frames every frame.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
from scipy import ndimage

from tnmjx.errors import DesignError
from tnmjx.render.style import RenderStyle, SceneParts


@dataclasses.dataclass(frozen=True)
class CameraPath:
    """A free camera per frame.

    Attributes:
        lookat: (F, 3) m.
        distance: (F,) m.
        azimuth, elevation: deg, the same for every frame.
    """

    lookat: np.ndarray
    distance: np.ndarray
    azimuth: float
    elevation: float

    def __len__(self) -> int:
        return len(self.distance)

    def camera(self, i: int) -> mujoco.MjvCamera:
        """The :class:`mujoco.MjvCamera` of frame ``i``."""
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_FREE
        cam.lookat[:] = self.lookat[i]
        cam.distance = float(self.distance[i])
        cam.azimuth = self.azimuth
        cam.elevation = self.elevation
        return cam


def camera_axes(azimuth: float, elevation: float) -> np.ndarray:
    """(3, 3) rows right, up, forward of MuJoCo's free camera at these angles (deg)."""
    a, e = math.radians(azimuth), math.radians(elevation)
    forward = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    up = np.array([-math.sin(e) * math.cos(a), -math.sin(e) * math.sin(a), math.cos(e)])
    return np.stack([np.cross(forward, up), up, forward])


def framed_points(model: mujoco.MjModel, qpos: np.ndarray, parts: SceneParts | None = None) -> np.ndarray:
    """Points to keep in view per frame: knots, MUs, debris box corners.

    Args:
        model: a capture model (a design's model or its render copy).
        qpos: (F, nq) generalized positions.

    Returns:
        (F, N_k^2 + 4 + 8, 3) world positions, m.
    """
    parts = SceneParts.of(model) if parts is None else parts
    data = mujoco.MjData(model)
    g = parts.debris_geom
    centre, half = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    local = centre + signs * half
    out = np.empty((len(qpos), len(parts.knot_body) + 4 + 8, 3))
    for i, q in enumerate(qpos):
        data.qpos[:] = q
        mujoco.mj_kinematics(model, data)
        corners = data.geom_xpos[g] + local @ data.geom_xmat[g].reshape(3, 3).T
        out[i] = np.concatenate([data.xpos[parts.knot_body], data.xpos[parts.mu_body], corners])
    return out


def _distances(points: np.ndarray, lookat: np.ndarray, axes: np.ndarray, tan_x: float, tan_y: float,
               min_distance: float) -> np.ndarray:
    """(F,) smallest camera distances that keep ``points`` (F, P, 3) in view around ``lookat`` (F, 3)."""
    rel = (points - lookat[:, None, :]) @ axes.T  # right, up, forward
    need = np.maximum(np.abs(rel[..., 0]) / tan_x, np.abs(rel[..., 1]) / tan_y) - rel[..., 2]
    # The nearest framed point must stay in front of the camera, well past the near plane.
    need = np.maximum(need, 1.5 * (-rel[..., 2]))
    return np.maximum(need.max(axis=1), min_distance)


def frame_camera(points: np.ndarray, *, azimuth: float, elevation: float, fovy: float, aspect: float,
                 margin: float = 1.15, reserve: tuple[float, float] = (0.0, 0.0),
                 min_distance: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Look-at points and distances that frame ``points``, frame by frame (see the module doc).

    Args:
        points: (F, P, 3) m.
        fovy: vertical field of view, deg.  aspect: width / height.
        margin: the points fill at most 1 / margin of the image.
        reserve: fractions of the image height at its top and bottom kept
            clear of the points (text bands).

    Returns:
        lookat (F, 3) m and distance (F,) m.
    """
    axes = camera_axes(azimuth, elevation)
    local = points @ axes.T
    centre = (0.5 * (local.min(axis=1) + local.max(axis=1))) @ axes
    tan_x, tan_y = _tangents(fovy, aspect, margin, reserve)
    dist = _distances(points, centre, axes, tan_x, tan_y, min_distance)
    return _shift(centre, dist, axes, fovy, reserve), dist


def _tangents(fovy, aspect, margin, reserve) -> tuple[float, float]:
    """Half-angle tangents of the part of the view the points may fill."""
    tan_full = math.tan(math.radians(fovy) / 2)
    return tan_full * aspect / margin, tan_full * (1.0 - reserve[0] - reserve[1]) / margin


def _shift(centre, dist, axes, fovy, reserve) -> np.ndarray:
    """Look-at points that put ``centre`` at the middle of the unreserved band of the image."""
    c = reserve[1] - reserve[0]  # the band's middle, in normalized device coordinates
    return centre - (c * math.tan(math.radians(fovy) / 2) * dist)[:, None] * axes[1]


def fit_camera(points: np.ndarray, t: np.ndarray, style: RenderStyle, *, fovy: float, aspect: float,
               reserve: tuple[float, float] = (0.0, 0.0), min_distance: float = 1.0) -> CameraPath:
    """The camera path of ``style.framing`` for the frames ``points`` (F, P, 3) m at times ``t`` (F,) s.

    ``reserve``: fractions of the image height at its top and bottom kept clear (text bands).
    """
    top, bottom = reserve
    if not (0 <= top < 1 and 0 <= bottom < 1 and top + bottom < 0.8):
        raise DesignError("reserve", f"{reserve!r}: too little of the image left to frame", "top + bottom < 0.8")
    kw = dict(azimuth=style.azimuth, elevation=style.elevation, fovy=fovy, aspect=aspect, margin=style.margin,
              reserve=reserve, min_distance=min_distance)
    F = len(points)
    if style.framing == "fixed" or F == 1:
        lookat, dist = frame_camera(points.reshape(1, -1, 3), **kw)
        return CameraPath(np.repeat(lookat, F, axis=0), np.repeat(dist, F), style.azimuth, style.elevation)
    dt = float(np.median(np.diff(t)))
    w = max(1, int(round(style.smooth_s / dt))) | 1  # odd, so that the windows are centred
    axes = camera_axes(style.azimuth, style.elevation)
    local = points @ axes.T
    centre = ndimage.uniform_filter1d((0.5 * (local.min(axis=1) + local.max(axis=1))) @ axes, w, axis=0,
                                      mode="nearest")
    tan_x, tan_y = _tangents(fovy, aspect, style.margin, reserve)
    need = _distances(points, centre, axes, tan_x, tan_y, min_distance)
    dist = ndimage.uniform_filter1d(ndimage.maximum_filter1d(need, w, mode="nearest"), (w // 2) | 1, mode="nearest")
    return CameraPath(_shift(centre, dist, axes, fovy, reserve), dist, style.azimuth, style.elevation)
