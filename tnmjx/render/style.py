"""How a capture looks: colours, sizes and lights, applied to a copy of a design's model.

The physics model of a design (:func:`tnmjx.model.fields.design_model`) is
made for simulation: its knots show as small white sites, its collision
spheres are hidden in group 3, its threads are 2 cm wide and its sky is
near-black.  Seen from the 30-80 m that frame a whole capture, that is a
few grey pixels.  :func:`render_model` returns a copy of the model with

* the knot collision geoms moved to a visible group and resized to a
  small marker (never their 0.45 L0 collision radius, which would hide the
  mesh), and every site hidden (the renderer's option);
* one colour per part: debris, knots, net threads, corner threads, closing
  thread, main tether, chaser, and one per MU (the same colour as its
  dashed reference path, see :mod:`tnmjx.render.overlay`);
* a light, uniform sky and a brighter headlight;
* an off-screen framebuffer at least as large as the image.

Thread widths and knot and MU radii are not fixed: :func:`apply_pixel_sizes`
sets them, frame by frame, to a number of pixels at the camera's distance
(with the physical size as the floor), so that the net reads the same when
the camera is 80 m away at the start and 25 m away at the end.  Only the
render copy is changed; no simulated quantity depends on it.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np

from tnmjx.errors import DesignError
from tnmjx.model import names

RGBA = tuple[float, float, float, float]


@dataclasses.dataclass(frozen=True, kw_only=True)
class RenderStyle:
    """Colours (RGBA in [0, 1]), marker sizes (pixels) and camera settings of a render.

    Attributes:
        sky: (3,) RGB of the uniform background.
        debris, knot, net, corner, closing, tether, chaser: RGBA of each part.
        mu: four RGBA, MU 1..4; each MU's reference path is drawn in its colour.
        thread_px: thread radius, pixels at the camera's look-at distance
            (the model's width is the floor).
        knot_px, knot_min: knot marker radius, pixels, and its floor, m.
        mu_px: MU radius, pixels (the model's MU radius is the floor).
        path_px: radius of the dashed reference-path segments, pixels.
        dashes: dashes per reference path.
        dash_duty: fraction of a dash period that is drawn.
        marker_px: radius of the reference point at the current time, pixels.
        slices: facets around MuJoCo's built-in spheres, capsules and
            cylinders (the model's 28 makes the ~400 thread capsules the
            bulk of a software-rendered frame's time).
        headlight_ambient, headlight_diffuse: headlight intensities (grey).
        azimuth, elevation: camera direction, deg (MuJoCo free camera:
            elevation < 0 looks down on the x-y plane).
        margin: the framed points fill at most 1 / margin of the image.
        framing: ``"track"`` (the camera follows debris and net, smoothed over
            ``smooth_s``) or ``"fixed"`` (one camera for every frame, framing
            all of them).
        smooth_s: smoothing window of the tracking camera, s.
        text: draw the time, phase and label overlay.
        legend: draw a colour legend (only at image widths >= 480 px).
    """

    sky: tuple[float, float, float] = (0.90, 0.93, 0.97)
    debris: RGBA = (0.55, 0.50, 0.44, 1.0)
    knot: RGBA = (0.04, 0.12, 0.42, 1.0)
    net: RGBA = (0.13, 0.32, 0.78, 1.0)
    corner: RGBA = (0.20, 0.20, 0.20, 1.0)
    closing: RGBA = (0.88, 0.08, 0.12, 1.0)
    tether: RGBA = (0.60, 0.48, 0.10, 1.0)
    chaser: RGBA = (0.85, 0.68, 0.20, 1.0)
    mu: tuple[RGBA, RGBA, RGBA, RGBA] = (
        (0.00, 0.62, 0.20, 1.0),
        (1.00, 0.50, 0.00, 1.0),
        (0.85, 0.10, 0.70, 1.0),
        (0.00, 0.62, 0.66, 1.0),
    )
    thread_px: float = 1.1
    knot_px: float = 2.2
    knot_min: float = 0.08
    mu_px: float = 6.0
    path_px: float = 1.1
    dashes: int = 36
    dash_duty: float = 0.55
    marker_px: float = 4.0
    slices: int = 16
    headlight_ambient: float = 0.45
    headlight_diffuse: float = 0.55
    azimuth: float = 35.0
    elevation: float = -28.0
    margin: float = 1.15
    framing: str = "track"
    smooth_s: float = 2.0
    text: bool = True
    legend: bool = True

    def __post_init__(self):
        for name in ("thread_px", "knot_px", "knot_min", "mu_px", "path_px", "marker_px", "margin", "smooth_s"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and value > 0):
                raise DesignError(name, f"value {value!r} must be a finite positive number", "> 0")
        if not self.margin >= 1:
            raise DesignError("margin", f"value {self.margin!r} would crop the framed points", ">= 1")
        if not (isinstance(self.slices, int) and 8 <= self.slices <= 64):
            raise DesignError("slices", f"value {self.slices!r}", "an integer in [8, 64]")
        if not (isinstance(self.dashes, int) and self.dashes >= 1):
            raise DesignError("dashes", f"value {self.dashes!r}", "an integer >= 1")
        if not 0 < self.dash_duty < 1:
            raise DesignError("dash_duty", f"value {self.dash_duty!r}", "(0, 1)")
        if self.framing not in ("track", "fixed"):
            raise DesignError("framing", f"unknown framing {self.framing!r}", "'track' or 'fixed'")
        if not -90 < self.elevation < 90:
            raise DesignError("elevation", f"value {self.elevation!r}", "(-90, 90) deg")
        if len(self.mu) != 4:
            raise DesignError("mu", f"{len(self.mu)} colours", "one per MU (4)")


@dataclasses.dataclass(frozen=True)
class SceneParts:
    """Ids of the parts of a capture model that the renderer colours, sizes and frames.

    Found by name (:mod:`tnmjx.model.names`), so any model of the family works
    without its :class:`~tnmjx.model.fields.ShapeIndex`.

    Attributes:
        n_k: knots per net side.
        knot_body, knot_geom: (N_k^2,) ids.
        mu_body, mu_geom: (4,) ids, MU 1..4.
        debris_body, debris_geom, chaser_geom: ids.
        net_tendon, corner_tendon, closing_tendon, tether_tendon: tendon ids per thread class.
    """

    n_k: int
    knot_body: np.ndarray
    knot_geom: np.ndarray
    mu_body: np.ndarray
    mu_geom: np.ndarray
    debris_body: int
    debris_geom: int
    chaser_geom: int
    net_tendon: np.ndarray
    corner_tendon: np.ndarray
    closing_tendon: np.ndarray
    tether_tendon: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel) -> SceneParts:
        """Look the parts up in ``model``; a DesignError names what is missing."""
        B, G, T = mujoco.mjtObj.mjOBJ_BODY, mujoco.mjtObj.mjOBJ_GEOM, mujoco.mjtObj.mjOBJ_TENDON

        def oid(kind, name, required=True):
            i = mujoco.mj_name2id(model, kind, name)
            if i < 0 and required:
                raise DesignError("model", f"no {kind.name[6:].lower()} named {name!r}: not a tnmjx capture model")
            return i

        n_k = 0
        while oid(B, names.knot(n_k, n_k), required=False) >= 0:
            n_k += 1
        if n_k < 2:
            raise DesignError("model", "fewer than 2 x 2 knots: not a tnmjx capture model")
        knots = [(a, b) for a in range(n_k) for b in range(n_k)]

        def tendons(name_of, start=0):
            out, j = [], start
            while (i := oid(T, name_of(j), required=False)) >= 0:
                out.append(i)
                j += 1
            return np.array(out, dtype=int)

        corner, closing, tether = tendons(names.corner_thread, 1), tendons(names.closing_thread), tendons(
            names.tether_thread)
        special = set(corner) | set(closing) | set(tether)
        return cls(
            n_k=n_k,
            knot_body=np.array([oid(B, names.knot(a, b)) for a, b in knots]),
            knot_geom=np.array([oid(G, names.knot_geom(a, b)) for a, b in knots]),
            mu_body=np.array([oid(B, names.mu(i)) for i in range(1, 5)]),
            mu_geom=np.array([oid(G, names.mu_geom(i)) for i in range(1, 5)]),
            debris_body=oid(B, names.DEBRIS),
            debris_geom=oid(G, names.DEBRIS_GEOM),
            chaser_geom=oid(G, names.CHASER_GEOM),
            net_tendon=np.array([i for i in range(model.ntendon) if i not in special], dtype=int),
            corner_tendon=corner,
            closing_tendon=closing,
            tether_tendon=tether,
        )


def render_model(model: mujoco.MjModel, style: RenderStyle, width: int, height: int) -> mujoco.MjModel:
    """A copy of ``model`` coloured and lit for rendering (see the module doc); ``model`` is not changed."""
    parts = SceneParts.of(model)
    m = model.__copy__()
    m.geom_group[parts.knot_geom] = 0
    m.geom_rgba[parts.knot_geom] = style.knot
    m.geom_rgba[parts.mu_geom] = style.mu
    m.geom_rgba[parts.debris_geom] = style.debris
    m.geom_rgba[parts.chaser_geom] = style.chaser
    for ids, rgba in ((parts.net_tendon, style.net), (parts.corner_tendon, style.corner),
                      (parts.closing_tendon, style.closing), (parts.tether_tendon, style.tether)):
        m.tendon_rgba[ids] = rgba
    # Knot markers, not collision spheres: apply_pixel_sizes sets their radius per frame.
    m.geom_size[parts.knot_geom, 0] = style.knot_min
    sky = np.round(255 * np.clip(style.sky, 0, 1)).astype(np.uint8)
    for t in range(m.ntex):
        if m.tex_type[t] == mujoco.mjtTexture.mjTEXTURE_SKYBOX:
            n = m.tex_width[t] * m.tex_height[t]
            adr, ch = m.tex_adr[t], m.tex_nchannel[t]
            block = m.tex_data[adr : adr + n * ch].reshape(n, ch)
            block[:, :3] = sky
    m.vis.headlight.ambient = [style.headlight_ambient] * 3
    m.vis.headlight.diffuse = [style.headlight_diffuse] * 3
    m.vis.headlight.specular = [0.1] * 3
    m.vis.quality.numslices = style.slices
    m.vis.quality.numstacks = max(6, style.slices // 2)
    m.vis.global_.offwidth = int(width)
    m.vis.global_.offheight = int(height)
    return m


@dataclasses.dataclass(frozen=True)
class BaseSizes:
    """The physical sizes :func:`apply_pixel_sizes` never goes below (m)."""

    tendon_width: np.ndarray
    mu_radius: np.ndarray

    @classmethod
    def of(cls, model: mujoco.MjModel, parts: SceneParts) -> BaseSizes:
        return cls(np.array(model.tendon_width), np.array(model.geom_size[parts.mu_geom, 0]))


def apply_pixel_sizes(m: mujoco.MjModel, parts: SceneParts, base: BaseSizes, style: RenderStyle,
                      pixel: float) -> None:
    """Set thread widths and knot and MU radii of the render model ``m`` for a pixel of ``pixel`` m."""
    m.tendon_width[:] = np.maximum(base.tendon_width, style.thread_px * pixel)
    m.geom_size[parts.knot_geom, 0] = max(style.knot_min, style.knot_px * pixel)
    m.geom_size[parts.mu_geom, 0] = np.maximum(base.mu_radius, style.mu_px * pixel)
