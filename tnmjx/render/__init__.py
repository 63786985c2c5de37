"""Off-screen rendering of capture missions: key frames (PNG) and video (mp4).

The images are MuJoCo's own OpenGL renderer (:class:`mujoco.Renderer`),
off-screen; on a machine without a display the command's environment selects
OSMesa (``MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa``, as the Makefile's
targets set it; the library never sets environment variables, and where no
OpenGL context can be made it raises :class:`~tnmjx.errors.RenderError`,
saying what to set).  Written by hand here: the framing camera that keeps
the debris and the whole net in view (:mod:`~tnmjx.render.camera`), the
render copy of a design's model with part colours and pixel-sized threads
and markers (:mod:`~tnmjx.render.style`), the dashed reference paths of the
MUs drawn into MuJoCo's scene and the Pillow text band
(:mod:`~tnmjx.render.overlay`).

- :func:`render_capture`: simulate one design and write its key frames and mp4;
- :func:`render_outcome`: the same from recorded :class:`~tnmjx.sim.Outcomes`
  (``SimConfig(frame_rate=...)``), without simulating again;
- :func:`render_frames` / :func:`render_iter`: frames of any trajectory of a
  design's model, as arrays; :class:`CaptureRenderer` for single frames and
  MuJoCo segmentation images.

    MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa tnmjx render --design baseline --out renders/baseline
"""

from tnmjx.render.camera import CameraPath, fit_camera, frame_camera, framed_points
from tnmjx.render.capture import KEY_TIMES, RenderResult, key_frame_indices, render_capture, render_outcome
from tnmjx.render.frames import CaptureRenderer, render_frames, render_iter
from tnmjx.render.overlay import ReferencePaths, design_label, mission_phase
from tnmjx.render.style import RenderStyle, SceneParts, render_model

__all__ = [
    "KEY_TIMES", "CameraPath", "CaptureRenderer", "ReferencePaths", "RenderResult", "RenderStyle", "SceneParts",
    "design_label", "fit_camera", "frame_camera", "framed_points", "key_frame_indices", "mission_phase",
    "render_capture", "render_frames", "render_iter", "render_model", "render_outcome",
]
