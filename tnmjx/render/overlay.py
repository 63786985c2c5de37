"""Overlays of a capture render: the MUs' dashed reference paths and the text band.

Both are written by hand.  MuJoCo has no dashed line: each reference path
(the minimum-energy cubic the MPC tracks, :mod:`tnmjx.control.reference`,
from t = 0 to t_f) is cut by arc length into ``style.dashes`` periods, the
first ``dash_duty`` of each drawn as a thin capsule, and added to the
:class:`mujoco.MjvScene` after :func:`mujoco.mjv_updateScene` as decoration
geoms (``mjv_connector``), so they are shaded, depth-tested and occluded like
the model.  A dash's radius is ``path_px`` pixels at its own depth (its
midpoint's distance along the camera's forward axis), not at the look-at
point's, so a stretch of path that passes close to the camera stays a thin
line instead of a thick bar across the image.  A dash's pattern is fixed
along the path, so dashes do not crawl from frame to frame.  The reference
point at the current time is a sphere on the path, and the aiming point (the
path's end) a small cube.

The text band (time, mission phase, design label, a per-frame caption and a
colour legend) is drawn with Pillow on the rendered image.
"""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
from PIL import Image, ImageDraw, ImageFont

from tnmjx.design import Design, Scenario, Timeline
from tnmjx.render.style import RenderStyle

#: Capsules per dash (a dash is short enough to be straight).
_PIECES = 1


@dataclasses.dataclass(frozen=True)
class ReferencePaths:
    """The four MUs' reference paths, sampled.

    Attributes:
        t: (S,) s, from 0 to t_f.
        r: (4, S, 3) positions, m (world frame, MU 1..4).
    """

    t: np.ndarray
    r: np.ndarray

    @classmethod
    def of(cls, design: Design, scenario: Scenario, timeline: Timeline, samples: int = 400) -> ReferencePaths:
        """The paths :func:`tnmjx.sim.mission.run_mission` gives the MPC for ``design`` (same construction)."""
        from tnmjx.control import minimum_energy_path, mission_targets, reference_state

        targets = mission_targets(design, scenario, timeline)
        path = minimum_energy_path(targets.r_0, targets.v_0, targets.r_final, targets.v_final, timeline.t_f)
        t = np.linspace(0.0, timeline.t_f, samples)
        r, _, _ = reference_state(path, t[:, None])  # (S, 4, 3)
        return cls(t, np.transpose(np.asarray(r), (1, 0, 2)))

    def at(self, t: float) -> np.ndarray:
        """(4, 3) reference positions at ``t`` s (the aiming points after t_f)."""
        tc = float(np.clip(t, self.t[0], self.t[-1]))
        return np.stack([[np.interp(tc, self.t, self.r[i, :, k]) for k in range(3)] for i in range(len(self.r))])

    def dashes(self, n: int, duty: float) -> np.ndarray:
        """(4, n * _PIECES, 2, 3) capsule end points of the dashed paths, m."""
        out = []
        for r in self.r:
            s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(r, axis=0), axis=1))])
            period = s[-1] / n
            starts = period * np.arange(n)
            ends = starts + duty * period
            knots = starts[:, None] + (ends - starts)[:, None] * np.linspace(0, 1, _PIECES + 1)[None, :]
            pts = np.stack([np.interp(knots, s, r[:, k]) for k in range(3)], axis=-1)  # (n, pieces + 1, 3)
            out.append(np.stack([pts[:, :-1], pts[:, 1:]], axis=2).reshape(n * _PIECES, 2, 3))
        return np.stack(out)


def overlay_geoms(n_dashes: int) -> int:
    """Scene geoms the path overlay adds per frame (for ``scene.maxgeom``)."""
    return 4 * (n_dashes * _PIECES + 2)


def add_paths(scene: mujoco.MjvScene, dashes: np.ndarray, now: np.ndarray, aim: np.ndarray, style: RenderStyle,
              pixel: float, distance: float) -> int:
    """Append the dashed paths and their markers to ``scene`` (after ``mjv_updateScene``).

    Sizes are in pixels at each geom's own depth along the scene camera's
    forward axis (``scene.camera[0]``), with a pixel ``pixel`` m wide at
    ``distance`` m; a geom nearer than 1 % of ``distance`` (or behind the
    camera) is sized as at 1 %.

    Args:
        dashes: (4, D, 2, 3) from :meth:`ReferencePaths.dashes`.
        now: (4, 3) reference points at the frame's time.  aim: (4, 3) aiming points.
        pixel: size of a pixel at the camera's look-at distance, m.
        distance: the camera's look-at distance, m.

    Returns:
        The number of geoms added.

    Raises:
        RuntimeError: the scene has no room (its ``maxgeom`` is too small).
    """
    need = dashes.shape[0] * (dashes.shape[1] + 2)
    if scene.ngeom + need > scene.maxgeom:
        raise RuntimeError(f"scene.maxgeom {scene.maxgeom} too small for {scene.ngeom} + {need} geoms")
    cam = scene.camera[0]
    eye_pos, forward = np.array(cam.pos, dtype=float), np.array(cam.forward, dtype=float)

    def px_at(p: np.ndarray) -> float:
        """Size of a pixel at point ``p``'s depth, m."""
        return pixel * max(float((np.asarray(p) - eye_pos) @ forward), 0.01 * distance) / distance

    eye = np.eye(3).ravel()
    zero = np.zeros(3)

    def new(kind, size, pos, rgba):
        g = scene.geoms[scene.ngeom]
        mujoco.mjv_initGeom(g, kind, size, pos, eye, rgba)
        # mjv_initGeom leaves these to the caller: decoration, no model object, its own segmentation id.
        g.category = mujoco.mjtCatBit.mjCAT_DECOR
        g.objtype = mujoco.mjtObj.mjOBJ_UNKNOWN
        g.objid = -1
        g.segid = scene.ngeom
        g.transparent = bool(rgba[3] < 1)
        scene.ngeom += 1
        return g

    for i in range(dashes.shape[0]):
        rgba = np.array(style.mu[i], dtype=np.float32)
        for a, b in dashes[i]:
            radius = style.path_px * px_at(0.5 * (a + b))
            g = new(mujoco.mjtGeom.mjGEOM_CAPSULE, np.array([radius, 0.0, 0.0]), zero, rgba)
            mujoco.mjv_connector(g, mujoco.mjtGeom.mjGEOM_CAPSULE, radius, a, b)
        new(mujoco.mjtGeom.mjGEOM_SPHERE, np.full(3, style.marker_px * px_at(now[i])), now[i],
            np.array([*rgba[:3], 0.55], np.float32))
        new(mujoco.mjtGeom.mjGEOM_BOX, np.full(3, 0.7 * style.marker_px * px_at(aim[i])), aim[i], rgba)
    return need


def mission_phase(t: float, timeline: Timeline) -> str:
    """The mission phase at ``t`` s (SPEC section 3)."""
    eps = 1e-9
    if t >= timeline.t_end - eps:
        return "end of mission"
    if t >= timeline.t_close - eps:
        return "closing: winch reels in"
    if t >= timeline.t_f - eps:
        return "coasting"
    return "approach: MUs on MPC thrust"


def design_label(design: Design) -> str:
    """A one-line label of a design: combination, net shape and main sizes."""
    c = design.combo
    return (f"combination {design.combination} ({design.shape.name}, thruster {c.thruster.number}, "
            f"material {c.material.number}), L_net {design['L_net']:.3g} m, L_ct {design['L_ct']:.3g} m")


def _font(size: int):
    return ImageFont.load_default(size=size)


def _layout(H: int) -> tuple[int, int, int]:
    """(font size, legend font size, padding) in pixels for an image of height H."""
    size = max(9, int(round(H / 36)))
    return size, max(9, int(round(size * 0.8))), max(2, size // 3)


def text_bands(width: int, height: int, n_lines: int, *, legend: bool, style: RenderStyle) -> tuple[int, int]:
    """Heights (top, bottom) in pixels that :func:`draw_text` covers, which the camera keeps clear."""
    size, lsize, pad = _layout(height)
    top = pad + n_lines * (size + pad) if n_lines and style.text else 0
    bottom = lsize + 3 * pad if legend and style.text and style.legend and width >= 480 else 0
    return top, bottom


def draw_text(image: np.ndarray, lines: list[str], style: RenderStyle, *, legend: bool = True) -> np.ndarray:
    """The image with ``lines`` in a band at its top and (wide images) a colour legend at its bottom.

    Args:
        image: (H, W, 3) uint8.

    Returns:
        A new (H, W, 3) uint8 image.
    """
    H, W = image.shape[:2]
    size, lsize, pad = _layout(H)
    font = _font(size)
    img = Image.fromarray(image).convert("RGBA")
    layer = Image.new("RGBA", img.size, (0, 0, 0, 0))
    draw = ImageDraw.Draw(layer)
    lines = [line for line in lines if line]
    top, bottom = text_bands(W, H, len(lines), legend=legend, style=style)
    if top:
        draw.rectangle([0, 0, W, top], fill=(255, 255, 255, 170))
        for k, line in enumerate(lines):
            draw.text((pad + 2, pad + k * (size + pad)), line, font=font, fill=(20, 20, 30, 255))
    if bottom:
        items = [("debris", style.debris), ("net", style.net), ("closing thread", style.closing),
                 *[(f"MU {i + 1}", style.mu[i]) for i in range(4)]]
        lfont = _font(lsize)
        y0 = H - bottom + pad
        draw.rectangle([0, H - bottom, W, H], fill=(255, 255, 255, 170))
        x = pad + 2
        for text, rgba in items:
            colour = tuple(int(round(255 * c)) for c in rgba[:3]) + (255,)
            draw.rectangle([x, y0 + 2, x + lsize - 2, y0 + lsize], fill=colour)
            x += lsize + 3
            draw.text((x, y0), text, font=lfont, fill=(20, 20, 30, 255))
            x += int(math.ceil(draw.textlength(text, font=lfont))) + 3 * pad
        draw.text((x, y0), "dashed: MU reference paths", font=lfont, fill=(20, 20, 30, 255))
    return np.asarray(Image.alpha_composite(img, layer).convert("RGB"))
