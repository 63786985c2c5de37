"""The capture renderer: frames show debris and net, the overlay draws where the paths are, files and errors."""

import json
import math
import os

import mediapy
import mujoco
import numpy as np
import pytest
from scipy import ndimage

from tnmjx import baseline
from tnmjx.cli import main
from tnmjx.errors import DesignError, RenderError
from tnmjx.render import (
    CaptureRenderer,
    ReferencePaths,
    RenderStyle,
    SceneParts,
    frame_camera,
    key_frame_indices,
    render_capture,
    render_frames,
    render_model,
    render_outcome,
)
from tnmjx.render.camera import camera_axes
from tnmjx.sim import MissionConfig

GEOM = int(mujoco.mjtObj.mjOBJ_GEOM)
SKY = np.round(255 * np.array(RenderStyle().sky))


def _trajectory(short_capture):
    design, scenario, mission, _, model, out = short_capture
    return model, out.trajectory.qpos[0], out.trajectory.t, ReferencePaths.of(design, scenario, mission.timeline)


def test_frames_are_not_blank(gl, short_capture):
    model, qpos, t, paths = _trajectory(short_capture)
    images = render_frames(model, qpos, t, paths=paths, frames=[0, len(t) // 2, len(t) - 1], width=320, height=240)
    assert images.shape == (3, 240, 320, 3) and images.dtype == np.uint8
    for im in images:
        assert im.std() > 15
        not_sky = np.any(np.abs(im.astype(float) - SKY) > 25, axis=-1)
        assert 0.03 < not_sky.mean() < 0.9


def test_segmentation_shows_debris_and_knots(gl, short_capture):
    model, qpos, t, paths = _trajectory(short_capture)
    parts = SceneParts.of(model)
    with CaptureRenderer(model, qpos, t, paths=paths, width=320, height=240) as r:
        for i in (0, len(t) - 1):
            seg = r.segmentation(i)
            geoms = seg[..., 0][seg[..., 1] == GEOM]
            assert np.count_nonzero(geoms == parts.debris_geom) > 100, f"debris hardly visible in frame {i}"
            knots = np.intersect1d(geoms, parts.knot_geom)
            assert len(knots) >= 0.8 * len(parts.knot_geom), f"only {len(knots)} knots visible in frame {i}"
            assert len(np.intersect1d(geoms, parts.mu_geom)) >= 3
            tendons = seg[..., 0][seg[..., 1] == int(mujoco.mjtObj.mjOBJ_TENDON)]
            assert np.isin(parts.closing_tendon, tendons).sum() >= 6


def test_framing_keeps_every_point_in_the_free_band():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(5, 60, 3)) * [10.0, 10.0, 25.0] + [5.0, 5.0, -30.0]
    fovy, aspect, reserve = 45.0, 4 / 3, (0.1, 0.05)
    lookat, dist = frame_camera(points, azimuth=35.0, elevation=-28.0, fovy=fovy, aspect=aspect, reserve=reserve)
    right, up, fwd = camera_axes(35.0, -28.0)
    tan = math.tan(math.radians(fovy / 2))
    for p, c, d in zip(points, lookat, dist, strict=True):
        v = p - (c - d * fwd)
        z = v @ fwd
        assert np.all(z > 0)
        x = v @ right / z / (tan * aspect)  # -1 left, +1 right edge of the image
        y = v @ up / z / tan  # -1 bottom, +1 top
        assert np.all(np.abs(x) <= 1)
        assert np.all(y <= 1 - 2 * reserve[0]) and np.all(y >= -1 + 2 * reserve[1])
        # Tight: with the default margin 1.15 the points reach close to 1 / 1.15 of the free band.
        band_mid, band_half = reserve[1] - reserve[0], 1 - reserve[0] - reserve[1]
        fill = max(np.max(np.abs(x)), np.max(np.abs(y - band_mid)) / band_half)
        assert 0.75 < fill <= 1 / 1.15 + 0.02


def test_dashed_paths_draw_where_the_paths_are(gl, short_capture):
    model, qpos, t, paths = _trajectory(short_capture)
    style = RenderStyle(text=False)
    with CaptureRenderer(model, qpos, t, paths=paths, width=320, height=240, style=style) as r:
        with_paths = r.rgb(0, dashed=True).astype(int)
        without = r.rgb(0, dashed=False).astype(int)
        seg = r.segmentation(0, dashed=True)
    path_px = (seg[..., 0] == -1) & (seg[..., 1] == int(mujoco.mjtObj.mjOBJ_UNKNOWN))
    changed = np.any(np.abs(with_paths - without) > 30, axis=-1)
    assert path_px.sum() > 50 and changed.sum() > 50
    near_paths = ndimage.binary_dilation(path_px, iterations=2)
    assert (changed & near_paths).sum() >= 0.95 * changed.sum()
    assert (changed & path_px).sum() >= 0.5 * path_px.sum()


def test_dashes_are_as_wide_on_screen_near_the_camera_as_far_from_it(gl, short_capture):
    """A dash's radius is path_px pixels at its own depth: a stretch of path close to the camera is a thin
    line, not a bar sized for the look-at distance."""
    from tnmjx.render.overlay import overlay_geoms

    model, qpos, t, paths = _trajectory(short_capture)
    style = RenderStyle(text=False)
    with CaptureRenderer(model, qpos, t, paths=paths, width=320, height=240, style=style) as r:
        i = len(t) // 2
        r.rgb(i)
        scene = r._renderer.scene
        cam = scene.camera[0]
        eye, fwd = np.array(cam.pos), np.array(cam.forward)
        axis = camera_axes(r.camera.azimuth, r.camera.elevation)[2]  # forward
        # the scene's camera is the framing camera (to float32 trigonometry: 1e-3 of the distance)
        assert np.allclose(eye, r.camera.lookat[i] - r.camera.distance[i] * axis, atol=1e-3 * r.camera.distance[i])
        assert np.allclose(fwd, axis, atol=1e-3)
        added = [scene.geoms[k] for k in range(scene.ngeom - overlay_geoms(style.dashes), scene.ngeom)]
        dashes = [g for g in added if g.type == mujoco.mjtGeom.mjGEOM_CAPSULE]
        assert len(dashes) == 4 * style.dashes
        depth = np.array([(np.array(g.pos) - eye) @ fwd for g in dashes])
        radius = np.array([g.size[0] for g in dashes])
        per_m = style.path_px * 2 * math.tan(math.radians(r.fovy) / 2) / r.height  # radius / depth for path_px
        far = depth > 0.01 * r.camera.distance[i]
        assert far.sum() > 0.9 * len(dashes) and np.ptp(depth[far]) > 0.3 * np.median(depth[far])
        np.testing.assert_allclose(radius[far] / depth[far], per_m, rtol=1e-3)  # float32 geoms
        # at the look-at distance, exactly the size the threads are drawn at there
        np.testing.assert_allclose(per_m * r.camera.distance[i], style.path_px * r.pixel(i), rtol=1e-9)


def test_render_outcome_writes_key_frames_and_a_video(gl, short_capture, tmp_path, monkeypatch):
    design, scenario, mission, sm, _, out = short_capture
    import tnmjx.sim

    def no_simulation(*a, **k):
        raise AssertionError("rendering recorded outcomes must not simulate")

    monkeypatch.setattr(tnmjx.sim, "simulate", no_simulation)
    res = render_outcome(out, design, tmp_path, scenario=scenario, mission=mission, shape_model=sm, width=160,
                         height=120, progress=False)
    t = out.trajectory.t
    assert res.key_times == (0.0, t[-1]) and all(p.exists() for p in res.key_frames)  # 10, 18, 25 s skipped
    assert [p.name for p in res.key_frames] == ["t00.00s.png", "t02.50s.png"]
    assert res.fps == pytest.approx(20.0) and res.sim_seconds == 0.0
    video = mediapy.read_video(res.video)
    assert video.shape == (len(t), 120, 160, 3)
    assert video.metadata.fps == pytest.approx(20.0)
    assert video[-1].std() > 10


def test_an_interrupted_render_keeps_the_previous_files(gl, short_capture, tmp_path, failing_rename):
    """A render that fails before its files are whole (here at the first rename) leaves the previous key
    frames and video as they were, and no temporary file."""
    design, scenario, mission, sm, _, out = short_capture
    kw = dict(scenario=scenario, mission=mission, shape_model=sm, width=96, height=72, progress=False)
    render_outcome(out, design, tmp_path, **kw)
    old = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(old) == {"t00.00s.png", "t02.50s.png", "capture.mp4"}
    with failing_rename(), pytest.raises(OSError, match="disk gone"):
        render_outcome(out, design, tmp_path, **{**kw, "width": 160, "height": 120})
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old
    assert all(p.stat().st_mode & 0o777 == 0o644 for p in tmp_path.iterdir())


def test_key_frames_are_the_nearest_recorded_frames():
    t = np.arange(0, 701) * 0.05
    assert [t[i] for i in key_frame_indices(t, (0, 10, 18, 25, None), 35.0)] == pytest.approx([0, 10, 18, 25, 35])
    assert key_frame_indices(t, (17.99, 18.01), 35.0) == [360, 700]
    short = np.arange(0, 51) * 0.05
    assert key_frame_indices(short, (0, 10, 18, 25, None), 2.5) == [0, 50]
    assert key_frame_indices(short, (), 2.5) == [50]


def test_render_model_is_a_copy(short_capture):
    model = short_capture[4]
    rgba, width, group = model.geom_rgba.copy(), model.tendon_width.copy(), model.geom_group.copy()
    m = render_model(model, RenderStyle(), 320, 240)
    parts = SceneParts.of(m)
    assert np.all(m.geom_group[parts.knot_geom] == 0)
    assert np.array_equal(model.geom_rgba, rgba) and np.array_equal(model.tendon_width, width)
    assert np.array_equal(model.geom_group, group)


def test_bad_inputs_name_the_field(short_capture, tmp_path):
    design, scenario, mission, sm, model, out = short_capture
    qpos, t = out.trajectory.qpos[0], out.trajectory.t

    def field(fn, *a, **k):
        with pytest.raises(DesignError) as info:
            fn(*a, **k)
        return info.value.field

    assert field(render_frames, model, qpos, t, width=0) == "width"
    assert field(render_frames, model, qpos, t, height=-4) == "height"
    assert field(render_frames, model, qpos, t, width=2.5) == "width"
    assert field(render_frames, model, qpos[:, :-1], t) == "qpos"
    assert field(render_frames, model, qpos, t[:-1]) == "t"
    assert field(render_frames, model, np.where(np.arange(qpos.shape[1]) == 3, np.nan, qpos), t) == "qpos"
    assert field(render_frames, model, qpos, t[::-1]) == "t"
    assert field(render_frames, model, qpos, t, frames=[len(t)]) == "frames[0]"
    kw = dict(scenario=scenario, mission=mission, shape_model=sm, progress=False)
    assert field(render_outcome, out, design, tmp_path, times=(0.0, -1.0), **kw) == "times[1]"
    assert field(render_outcome, out, design, tmp_path, times=(float("nan"),), **kw) == "times[0]"
    assert field(render_outcome, out, design, tmp_path, rollout=1, **kw) == "rollout"
    assert field(render_outcome, out, design, tmp_path, width=161, height=120, **kw) == "width"
    no_traj = type(out)(**{**out.__dict__, "trajectory": None})
    assert field(render_outcome, no_traj, design, tmp_path, **kw) == "outcomes.trajectory"
    other = design.replace(combination=design.combination + 1)
    assert field(render_outcome, out, other, tmp_path, **kw) == "design"
    # Checked before any simulation.
    assert field(render_capture, design, tmp_path, fps=50.0) == "fps"
    assert field(render_capture, design, tmp_path, width=0) == "width"
    assert field(render_capture, design, tmp_path, times=("10",)) == "times[0]"
    with pytest.raises(DesignError, match="margin"):
        RenderStyle(margin=0.5)


def test_cli_writes_the_files(gl, tmp_path, capsys):
    out = tmp_path / "r"
    argv = ["render", "--design", "baseline", "--out", str(out), "--t-end", "1", "--width", "160", "--height", "120",
            "--fidelity", "production", "--quiet"]
    assert main(argv) == 0
    assert sorted(p.name for p in out.iterdir()) == ["capture.mp4", "t00.00s.png", "t01.00s.png"]
    assert mediapy.read_video(out / "capture.mp4").shape == (21, 120, 160, 3)
    assert "simulation" in capsys.readouterr().out


def test_no_gl_context_is_an_error_that_says_what_to_set(short_capture, tmp_path, capsys, monkeypatch):
    """Where MuJoCo cannot make an OpenGL context (no display, no OSMesa, or MUJOCO_GL unset when mujoco
    was imported), the renderer says so, names the variable's value and what to set; the CLI exits 2 with
    that message and writes no image."""
    import tnmjx.render.frames as frames

    model, qpos, t = short_capture[4], short_capture[5].trajectory.qpos[0], short_capture[5].trajectory.t

    def no_context(*_a, **_k):
        raise mujoco.FatalError("gladLoadGL error")

    monkeypatch.setattr(frames.mujoco, "Renderer", no_context)
    with pytest.raises(RenderError) as info:
        CaptureRenderer(model, qpos, t, width=160, height=120)
    text = str(info.value)
    assert "no OpenGL context for rendering (FatalError: gladLoadGL error)" in text
    assert f"MUJOCO_GL is {os.environ['MUJOCO_GL']!r}" in text and "MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa" in text
    monkeypatch.delenv("MUJOCO_GL")
    with pytest.raises(RenderError, match="MUJOCO_GL is unset"):
        render_frames(model, qpos, t, frames=[0], width=160, height=120)
    out = tmp_path / "r"
    argv = ["render", "--design", "baseline", "--out", str(out), "--t-end", "0.5", "--width", "160", "--height",
            "120", "--fidelity", "production", "--quiet"]
    assert main(argv) == 2
    assert "error: no OpenGL context for rendering" in capsys.readouterr().err
    assert not out.exists() or not any(out.iterdir())

    # an image larger than the model's offscreen buffer is mujoco's own error, not a missing context
    def too_large(*_a, **_k):
        raise ValueError("Image width 640 > framebuffer width 320")

    monkeypatch.setattr(frames.mujoco, "Renderer", too_large)
    with pytest.raises(ValueError, match="framebuffer width"):
        CaptureRenderer(model, qpos, t, width=160, height=120)


def test_cli_rejects_a_bad_design_file(tmp_path, capsys):
    path = tmp_path / "bad.json"
    data = json.loads(baseline().to_json())
    data["continuous"]["L_net"] = 40.0
    path.write_text(json.dumps(data))
    assert main(["render", "--design", str(path), "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert "L_net" in capsys.readouterr().err
    assert main(["render", "--design", str(tmp_path / "missing.json"), "--quiet"]) == 2
    assert "missing.json" in capsys.readouterr().err
    assert not (tmp_path / "r").exists()
    assert main(["render", "--t-end", "-1", "--out", str(tmp_path / "r"), "--quiet"]) == 2
    assert "--t-end" in capsys.readouterr().err


def test_shortened_mission_is_inferred_from_the_trajectory(gl, short_capture, tmp_path):
    design, scenario, _, sm, _, out = short_capture
    res = render_outcome(out, design, tmp_path, scenario=scenario, shape_model=sm, video=False, width=160,
                         height=120, progress=False)
    assert res.video is None and len(res.key_frames) == 2
    from tnmjx.render.capture import _mission_of

    assert _mission_of(2.5, None).timeline == MissionConfig().shortened(2.5).timeline
    assert _mission_of(35.0, None) == MissionConfig()
