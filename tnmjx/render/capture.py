"""Key frames and video of a capture mission: from a design (simulating it) or from recorded outcomes.

:func:`render_outcome` renders rollout b of an :class:`~tnmjx.sim.Outcomes`
that was simulated with a frame rate (``SimConfig(frame_rate=...)``), without
simulating again; :func:`render_capture` simulates one design and calls it.
Both write PNG key frames (t = 0, 10, 18, 25 s and the end of the mission by
default, each the nearest recorded frame) and an H.264 mp4 of every recorded
frame at the trajectory's frame rate (``mediapy.write_video``, ffmpeg),
rendering the frames one at a time so memory does not grow with the mission.
Each file is written under a temporary name and renamed when whole
(:func:`tnmjx.fileio.atomic_path`), so an interrupted render leaves the
previous frames and video, not truncated ones.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from PIL import Image

from tnmjx.design import Design, Scenario, reference_scenario
from tnmjx.errors import DesignError
from tnmjx.fileio import atomic_path
from tnmjx.model.config import ModelConfig
from tnmjx.model.fields import ShapeModel, build_shape, design_model
from tnmjx.render.frames import check_size, render_iter
from tnmjx.render.overlay import ReferencePaths, design_label
from tnmjx.render.style import RenderStyle
from tnmjx.sim.config import MissionConfig
from tnmjx.sim.mission import Outcomes

#: Key-frame times, s; None is the end of the mission.
KEY_TIMES: tuple[float | None, ...] = (0.0, 10.0, 18.0, 25.0, None)
VIDEO_NAME = "capture.mp4"


@dataclasses.dataclass(frozen=True)
class RenderResult:
    """What a render wrote.

    Attributes:
        key_frames: PNG paths, in time order.
        key_times: (K,) s, the recorded times of the key frames.
        video: the mp4 path, or None.
        fps: the video's frame rate, Hz.
        outcomes: the outcomes rendered.
        sim_seconds: wall time of the simulation (0 when rendering recorded outcomes).
        render_seconds: wall time of rendering and writing the files.
    """

    key_frames: tuple[Path, ...]
    key_times: tuple[float, ...]
    video: Path | None
    fps: float
    outcomes: Outcomes
    sim_seconds: float
    render_seconds: float


def key_frame_indices(t: np.ndarray, times: Sequence[float | None], t_end: float) -> list[int]:
    """Indices of the recorded frames nearest ``times`` (None: the end), in time order, without repeats.

    Times beyond the mission's end ``t_end`` (a shortened mission) are
    skipped; the last frame is always included.

    Raises:
        DesignError: a negative, non-finite or non-numeric time (``times[i]``).
    """
    t = np.asarray(t, dtype=float)
    out = {len(t) - 1}
    for k, x in enumerate(times):
        if x is None:
            continue
        if isinstance(x, bool) or not isinstance(x, (int, float, np.integer, np.floating)) or not math.isfinite(x) \
                or x < 0:
            raise DesignError(f"times[{k}]", f"{x!r} is not a time in the mission", f"0 to {t_end:g} s, or None")
        if x > t_end + 1e-9:
            continue
        out.add(int(np.argmin(np.abs(t - x))))
    return sorted(out)


def _check_image(width, height, video: bool) -> tuple[int, int]:
    width, height = check_size(width, height)
    if video and (width % 2 or height % 2):
        raise DesignError("width" if width % 2 else "height", f"{width}x{height} is an odd size",
                          "even numbers of pixels for the H.264 video")
    return width, height


def _mission_of(t_last: float, mission: MissionConfig | None) -> MissionConfig:
    if mission is not None:
        return mission
    full = MissionConfig()
    return full if abs(t_last - full.timeline.t_end) < 1e-6 else full.shortened(float(t_last))


def outcome_caption(outcomes: Outcomes, b: int) -> str:
    """One line of rollout ``b``'s outcome (success, I_CQI, locks, fuel, failure)."""
    r = outcomes.row(b)
    head = "captured" if r["success"] else "not captured"
    text = f"{head}: I_CQI {r['cqi']:.3g}, {r['n_locked']}/12 locked, fuel {r['fuel']:.4g} kg"
    if r["failure"] != "none":
        text += f", {r['failure']} failure at {r['failure_time']:.2f} s"
    return text


def render_outcome(
    outcomes: Outcomes,
    design: Design,
    out_dir: str | Path,
    *,
    rollout: int = 0,
    scenario: Scenario | None = None,
    mission: MissionConfig | None = None,
    shape_model: ShapeModel | None = None,
    model_config: ModelConfig | None = None,
    times: Sequence[float | None] = KEY_TIMES,
    video: bool = True,
    width: int = 960,
    height: int = 720,
    style: RenderStyle | None = None,
    label: str | None = None,
    progress: bool = True,
) -> RenderResult:
    """Render rollout ``rollout`` of recorded outcomes (no simulation).

    Args:
        outcomes: outcomes with a trajectory (simulated with ``SimConfig(frame_rate=...)``).
        design: the design of that rollout (its model gives the masses, sizes
            and thread lengths the trajectory belongs to).
        out_dir: folder for ``t<time>s.png`` key frames and ``capture.mp4``
            (created).
        scenario: the scenario simulated (default: the reference scenario).
        mission: the mission simulated, for the reference paths and phases
            (default: the full mission, or it shortened to the trajectory's
            last time).
        shape_model: the shape model simulated (default: built from
            ``model_config``, default :class:`ModelConfig`).
        times: key-frame times, s (None: the end).
        video: write the mp4 (width and height must then be even).
        width, height: image size, pixels.
        style: colours, sizes and camera (:class:`RenderStyle`).
        label: the design line of the text band (default: :func:`design_label`).
        progress: show a progress bar.

    Raises:
        DesignError: no trajectory, a rollout out of range, a design of
            another shape, a trajectory that does not fit the design's model,
            bad times or image sizes.
    """
    t_wall = time.perf_counter()
    if not isinstance(outcomes, Outcomes):
        raise DesignError("outcomes", f"expected Outcomes, got {type(outcomes).__name__}")
    traj = outcomes.trajectory
    if traj is None:
        raise DesignError("outcomes.trajectory", "the outcomes carry no trajectory",
                          "simulate with SimConfig(frame_rate=...)")
    if isinstance(rollout, bool) or not isinstance(rollout, (int, np.integer)) or not 0 <= rollout < len(traj.qpos):
        raise DesignError("rollout", f"{rollout!r} for {len(traj.qpos)} rollouts", f"0 to {len(traj.qpos) - 1}")
    if not isinstance(design, Design):
        raise DesignError("design", f"expected a Design, got {type(design).__name__}")
    width, height = _check_image(width, height, video)
    scenario = reference_scenario() if scenario is None else scenario
    t = np.asarray(traj.t, dtype=float)
    mission = _mission_of(float(t[-1]), mission)
    tl = mission.timeline
    if shape_model is None:
        shape_model = build_shape(design.shape, model_config)
    if design.shape != shape_model.shape:
        raise DesignError("design", f"shape {design.shape.name} with a {shape_model.shape.name} shape model",
                          shape_model.shape.name)
    model, _ = design_model(shape_model, design, scenario)
    qpos = traj.qpos[rollout]
    keys = key_frame_indices(t, times, tl.t_end)
    paths = ReferencePaths.of(design, scenario, tl)
    captions = [""] * len(t)
    captions[-1] = outcome_caption(outcomes, rollout)
    first = float(outcomes.first_contact[rollout])
    if math.isfinite(first):
        for i in np.flatnonzero(t >= first)[:-1]:
            captions[i] = f"first contact with the debris at {first:.2f} s"
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    fps = 1.0 / float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    frames = render_iter(model, qpos, t, paths=paths, timeline=tl, captions=captions,
                         label=design_label(design) if label is None else label, width=width, height=height,
                         style=style, frames=None if video else keys, progress=progress)
    key_set = set(keys)
    written = []

    def saved():
        for i, image in frames:
            if i in key_set:
                path = out_dir / f"t{t[i]:05.2f}s.png"
                with atomic_path(path) as tmp:
                    Image.fromarray(image).save(tmp)
                written.append(path)
            yield image

    video_path = None
    if video:
        import mediapy

        video_path = out_dir / VIDEO_NAME
        with atomic_path(video_path) as tmp:  # an interrupted render leaves no truncated video behind
            mediapy.write_video(tmp, saved(), fps=fps)
    else:
        for _ in saved():
            pass
    return RenderResult(tuple(written), tuple(float(t[i]) for i in keys), video_path, fps, outcomes, 0.0,
                        time.perf_counter() - t_wall)


def render_capture(
    design: Design,
    out_dir: str | Path,
    *,
    scenario: Scenario | None = None,
    sim_config=None,
    times: Sequence[float | None] = KEY_TIMES,
    video: bool = True,
    fps: float = 20.0,
    width: int = 960,
    height: int = 720,
    style: RenderStyle | None = None,
    label: str | None = None,
    progress: bool = True,
) -> RenderResult:
    """Simulate the capture mission of ``design`` and render it (see :func:`render_outcome`).

    Args:
        design: the design.
        out_dir: output folder.
        scenario: default the reference scenario.
        sim_config: a :class:`~tnmjx.sim.SimConfig` (default: C engine,
            reference fidelity, full mission); its frame rate is replaced by ``fps``.
        fps: frames recorded (and video frame rate), Hz, at most the control rate.
        times, video, width, height, style, label, progress: see :func:`render_outcome`.
    """
    from tnmjx.sim import SimConfig, simulate

    if not isinstance(design, Design):
        raise DesignError("design", f"expected a Design, got {type(design).__name__}")
    sim_config = SimConfig() if sim_config is None else sim_config
    if not isinstance(sim_config, SimConfig):
        raise DesignError("sim_config", f"expected a SimConfig, got {type(sim_config).__name__}")
    rate = 1.0 / sim_config.mission.timeline.dt_control
    if isinstance(fps, bool) or not isinstance(fps, (int, float)) or not 0 < fps <= rate + 1e-9:
        raise DesignError("fps", f"{fps!r} frames per second", f"(0, {rate:g}] Hz, the control rate at most")
    _check_image(width, height, video)
    key_frame_indices(np.zeros(1), times, sim_config.mission.timeline.t_end)  # times checked before simulating
    scenario = reference_scenario() if scenario is None else scenario
    sim_config = dataclasses.replace(sim_config.resolved(), frame_rate=float(fps))
    shape_model = build_shape(design.shape, sim_config.model)
    t0 = time.perf_counter()
    outcomes = simulate(shape_model, [design], scenario, sim_config, progress=progress)
    sim_seconds = time.perf_counter() - t0
    res = render_outcome(outcomes, design, out_dir, scenario=scenario, mission=sim_config.mission,
                         shape_model=shape_model, times=times, video=video, width=width, height=height, style=style,
                         label=label, progress=progress)
    return dataclasses.replace(res, sim_seconds=sim_seconds)
