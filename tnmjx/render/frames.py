"""Off-screen frames of a capture trajectory.

The images are MuJoCo's own OpenGL renderer (:class:`mujoco.Renderer`) on
whatever GL backend the entry point selected; on a headless machine that is
OSMesa (``MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa``, set by the caller: the
library never sets environment variables).  What is written here by hand is
the framing camera (:mod:`tnmjx.render.camera`), the per-frame pixel-sized
threads and markers (:mod:`tnmjx.render.style`) and the overlays
(:mod:`tnmjx.render.overlay`).

Frame i of a trajectory is rendered from ``qpos[i]`` alone: the positions
are set, the kinematics and tendon paths computed (``mj_fwdPosition``), and
the scene drawn.  The render works on a styled copy of the model; the
caller's model is never changed.
"""

from __future__ import annotations

import math
import os
from collections.abc import Iterator, Sequence

import mujoco
import numpy as np

from tnmjx.design import Timeline
from tnmjx.errors import DesignError, RenderError
from tnmjx.render.camera import CameraPath, fit_camera, framed_points
from tnmjx.render.overlay import ReferencePaths, add_paths, draw_text, mission_phase, overlay_geoms, text_bands
from tnmjx.render.style import BaseSizes, RenderStyle, SceneParts, apply_pixel_sizes, render_model

#: Largest image side accepted, pixels.
MAX_SIDE = 8192


def no_gl_context(exc: BaseException) -> str:
    """What to do when MuJoCo cannot make an OpenGL context (``exc``: what it raised)."""
    gl = os.environ.get("MUJOCO_GL")
    return (f"no OpenGL context for rendering ({type(exc).__name__}: {str(exc).strip() or 'no message'}); "
            f"MUJOCO_GL is {'unset' if gl is None else repr(gl)}. On a machine without a display, install "
            "libosmesa6 (the README's commands do) and start the command with MUJOCO_GL=osmesa "
            "PYOPENGL_PLATFORM=osmesa in its environment, as the Makefile does: MuJoCo reads the variable once, "
            "when Python first imports it, so setting it later in a running program has no effect")


def check_size(width, height) -> tuple[int, int]:
    """``(width, height)`` as ints; a DesignError names a bad one."""
    for name, value in (("width", width), ("height", height)):
        if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
            raise DesignError(name, f"{value!r} is not an integer number of pixels", f"1 to {MAX_SIDE}")
        if not 0 < value <= MAX_SIDE:
            raise DesignError(name, f"{value} pixels", f"1 to {MAX_SIDE}")
    return int(width), int(height)


def check_trajectory(model: mujoco.MjModel, qpos, t) -> tuple[np.ndarray, np.ndarray]:
    """``qpos`` (F, nq) and ``t`` (F,) as float arrays, checked against ``model``."""
    qpos = np.asarray(qpos, dtype=float)
    t = np.asarray(t, dtype=float)
    if qpos.ndim != 2:
        raise DesignError("qpos", f"shape {qpos.shape}: one rollout's frames expected", "(F, nq)")
    if qpos.shape[1] != model.nq:
        raise DesignError("qpos", f"{qpos.shape[1]} coordinates per frame, the model has nq = {model.nq}",
                          f"(F, {model.nq}); the trajectory must come from this design's model")
    if t.shape != (qpos.shape[0],):
        raise DesignError("t", f"shape {t.shape} for {qpos.shape[0]} frames", f"({qpos.shape[0]},)")
    if qpos.shape[0] == 0:
        raise DesignError("qpos", "no frames", "at least one frame")
    if not np.all(np.isfinite(qpos)):
        raise DesignError("qpos", "non-finite positions", "finite numbers")
    if not (np.all(np.isfinite(t)) and np.all(np.diff(t) > 0)):
        raise DesignError("t", "frame times must be finite and increasing")
    return qpos, t


class CaptureRenderer:
    """A styled render model, its MuJoCo renderer and a camera path, for one trajectory.

    Use as a context manager (or call :meth:`close`): the OpenGL context is
    freed explicitly, never at interpreter exit.

    Args:
        model: the design's MjModel (the trajectory's qpos layout).
        qpos: (F, nq), t: (F,) s, the trajectory.
        paths: the MUs' reference paths, or None for none.
        width, height: image size, pixels.
        style: a :class:`RenderStyle` (default: the default style).
        camera: a :class:`CameraPath` of F frames (default: fitted to the
            trajectory by ``style.framing``).
        reserve: pixel rows (top, bottom) the fitted camera keeps clear (text bands).
    """

    def __init__(self, model: mujoco.MjModel, qpos, t, *, paths: ReferencePaths | None = None, width: int = 640,
                 height: int = 480, style: RenderStyle | None = None, camera: CameraPath | None = None,
                 reserve: tuple[int, int] = (0, 0)):
        self.width, self.height = check_size(width, height)
        self.qpos, self.t = check_trajectory(model, qpos, t)
        self.style = RenderStyle() if style is None else style
        self.model = render_model(model, self.style, self.width, self.height)
        self.parts = SceneParts.of(self.model)
        self._base = BaseSizes.of(self.model, self.parts)
        self.fovy = float(self.model.vis.global_.fovy)
        if camera is None:
            camera = fit_camera(framed_points(self.model, self.qpos, self.parts), self.t, self.style, fovy=self.fovy,
                                aspect=self.width / self.height,
                                reserve=(reserve[0] / self.height, reserve[1] / self.height))
        elif len(camera) != len(self.t):
            raise DesignError("camera", f"{len(camera)} frames for a trajectory of {len(self.t)}", f"{len(self.t)}")
        self.camera = camera
        self.paths = paths
        self._dashes = None if paths is None else paths.dashes(self.style.dashes, self.style.dash_duty)
        n_extra = overlay_geoms(self.style.dashes) if paths is not None else 0
        max_geom = max(10000, self.model.ngeom + self.model.nsite + 4 * self.model.ntendon + n_extra + 100)
        self.data = mujoco.MjData(self.model)
        self.option = mujoco.MjvOption()
        self.option.sitegroup[:] = 0
        try:
            self._renderer = mujoco.Renderer(self.model, self.height, self.width, max_geom=max_geom)
        except ValueError:  # an image larger than the model's offscreen buffer: mujoco's message says so
            raise
        except Exception as exc:  # noqa: BLE001 - whatever the GL backend raises when it cannot make a context
            raise RenderError(no_gl_context(exc)) from exc
        # Shadows of the threads fall on the debris as thin dark curves that read as more net.
        self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> CaptureRenderer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def pixel(self, i: int) -> float:
        """Size of one pixel at frame ``i``'s look-at distance, m."""
        return 2.0 * self.camera.distance[i] * math.tan(math.radians(self.fovy) / 2) / self.height

    def _scene(self, i: int, dashed: bool) -> None:
        if self._renderer is None:
            raise RuntimeError("the renderer is closed")
        if not 0 <= i < len(self.t):
            raise DesignError("frame", f"index {i} of {len(self.t)} frames", f"0 to {len(self.t) - 1}")
        px = self.pixel(i)
        apply_pixel_sizes(self.model, self.parts, self._base, self.style, px)
        self.data.qpos[:] = self.qpos[i]
        mujoco.mj_fwdPosition(self.model, self.data)
        self._renderer.update_scene(self.data, self.camera.camera(i), self.option)
        if dashed and self.paths is not None:
            add_paths(self._renderer.scene, self._dashes, self.paths.at(self.t[i]), self.paths.r[:, -1], self.style,
                      px, float(self.camera.distance[i]))

    def rgb(self, i: int, *, dashed: bool = True) -> np.ndarray:
        """Frame ``i`` without text, (H, W, 3) uint8."""
        self._scene(i, dashed)
        self._renderer.disable_segmentation_rendering()
        return self._renderer.render()

    def segmentation(self, i: int, *, dashed: bool = True) -> np.ndarray:
        """Frame ``i`` as MuJoCo segmentation, (H, W, 2) int32: object id and ``mjtObj`` type per pixel.

        Background pixels are (-1, -1); the path overlay's are (-1, 0).
        """
        self._scene(i, dashed)
        self._renderer.enable_segmentation_rendering()
        try:
            return self._renderer.render()
        finally:
            self._renderer.disable_segmentation_rendering()


def render_iter(
    model: mujoco.MjModel,
    qpos,
    t,
    *,
    paths: ReferencePaths | None = None,
    timeline: Timeline | None = None,
    label: str = "",
    captions: Sequence[str] | None = None,
    width: int = 640,
    height: int = 480,
    style: RenderStyle | None = None,
    camera: CameraPath | None = None,
    frames: Sequence[int] | None = None,
    dashed: bool = True,
    progress: bool = False,
) -> Iterator[tuple[int, np.ndarray]]:
    """Render frames one at a time (constant memory, e.g. into a video); see :func:`render_frames`.

    Returns:
        An iterator of (i, image): the frame index and its (H, W, 3) uint8 image.  The OpenGL context
        lives while the iterator runs and is freed when it ends or is closed.
    """
    # Checked here, not on the first next(): a bad input fails at the call.
    check_size(width, height)
    qpos, t = check_trajectory(model, qpos, t)
    F = len(t)
    order = list(range(F)) if frames is None else list(frames)
    for k, i in enumerate(order):
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < F:
            raise DesignError(f"frames[{k}]", f"{i!r} is not a frame index", f"integers 0 to {F - 1}")
    if captions is not None and len(captions) != F:
        raise DesignError("captions", f"{len(captions)} captions for {F} frames", f"{F} or None")
    if camera is not None and len(camera) != F:
        raise DesignError("camera", f"{len(camera)} frames for a trajectory of {F}", f"{F}")
    return _frames(model, qpos, t, order, paths=paths, timeline=timeline, label=label, captions=captions,
                   width=width, height=height, style=style, camera=camera, dashed=dashed, progress=progress)


def _frames(model, qpos, t, order, *, paths, timeline, label, captions, width, height, style, camera, dashed,
            progress) -> Iterator[tuple[int, np.ndarray]]:
    from tqdm.auto import tqdm

    style = RenderStyle() if style is None else style
    n_lines = 1 + bool(label) + bool(captions is not None and any(captions))
    reserve = text_bands(width, height, n_lines, legend=paths is not None, style=style)
    with CaptureRenderer(model, qpos, t, paths=paths, width=width, height=height, style=style, camera=camera,
                         reserve=reserve) as renderer:
        for i in tqdm(order, desc="render", unit="frame", disable=not progress, leave=False):
            image = renderer.rgb(i, dashed=dashed)
            if renderer.style.text:
                head = f"t = {renderer.t[i]:6.2f} s"
                if timeline is not None:
                    head += f"   {mission_phase(renderer.t[i], timeline)}"
                lines = [head, label, "" if captions is None else captions[i]]
                image = draw_text(image, lines, renderer.style, legend=paths is not None)
            yield int(i), image


def render_frames(
    model: mujoco.MjModel,
    qpos,
    t,
    *,
    paths: ReferencePaths | None = None,
    timeline: Timeline | None = None,
    label: str = "",
    captions: Sequence[str] | None = None,
    width: int = 640,
    height: int = 480,
    style: RenderStyle | None = None,
    camera: CameraPath | None = None,
    frames: Sequence[int] | None = None,
    dashed: bool = True,
    progress: bool = False,
) -> np.ndarray:
    """Render frames of a recorded trajectory (no simulation).

    Args:
        model: the MjModel the trajectory belongs to (the design's model,
            :func:`tnmjx.model.fields.design_model`), not changed.
        qpos: (F, nq) generalized positions, e.g. ``outcomes.trajectory.qpos[b]``.
        t: (F,) frame times, s.
        paths: the MUs' reference paths to draw dashed (None: none).
        timeline: the mission timeline, for the phase in the text band (None: no phase).
        label: a line of text under the time (e.g. :func:`~tnmjx.render.overlay.design_label`).
        captions: F lines of per-frame text, or None.
        width, height: image size, pixels.
        style: colours, sizes and camera settings.
        camera: a camera per frame (default: fitted to all F frames, so a
            subset of frames is framed as in the full video).
        frames: indices of the frames to render (default: all).
        dashed: draw the reference paths (with ``paths``).
        progress: show a progress bar.

    Returns:
        (n, H, W, 3) uint8, n = len(frames) (F by default).

    Raises:
        DesignError: a bad size, a qpos that does not fit the model, bad times or frame indices.
    """
    images = [image for _, image in render_iter(
        model, qpos, t, paths=paths, timeline=timeline, label=label, captions=captions, width=width, height=height,
        style=style, camera=camera, frames=frames, dashed=dashed, progress=progress)]
    return np.stack(images)
