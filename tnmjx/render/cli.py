"""Subcommand ``render`` of the ``tnmjx`` command.

:func:`add_commands` registers it on the main parser's subparsers.  It
simulates one design (C engine) with a recorded trajectory and writes the
key frames and the mp4 (see :func:`tnmjx.render.render_capture`).  Set the
GL backend in the environment on a machine without a display:

    MUJOCO_GL=osmesa PYOPENGL_PLATFORM=osmesa tnmjx render --design baseline --out renders/baseline
    tnmjx render --design my_design.json --t-end 3 --width 640 --height 480 --no-video
"""

from __future__ import annotations

from pathlib import Path

from tnmjx.errors import DesignError


def _cmd_render(args) -> int:
    from tnmjx.cli import _load_design
    from tnmjx.model import ModelConfig
    from tnmjx.render import design_label, render_capture
    from tnmjx.sim import FIDELITIES, MissionConfig, SimConfig

    design = _load_design(args.design)
    if args.t_end is not None and not args.t_end > 0:
        raise DesignError("--t-end", f"value {args.t_end!r} must be positive", "> 0 s")
    mission = MissionConfig() if args.t_end is None else MissionConfig().shortened(args.t_end)
    config = SimConfig(engine="mujoco", mission=mission, fidelity=FIDELITIES[args.fidelity], model=ModelConfig())
    name = "baseline" if args.design == "baseline" else Path(args.design).stem
    out = Path("renders") / name if args.out is None else Path(args.out)
    label = f"{name}: {design_label(design)}"
    res = render_capture(design, out, sim_config=config, video=not args.no_video, fps=args.fps, width=args.width,
                         height=args.height, label=label, progress=not args.quiet)
    for path, t in zip(res.key_frames, res.key_times, strict=True):
        print(f"key frame t = {t:6.2f} s  {path}")
    if res.video is not None:
        print(f"video {res.video} ({len(res.outcomes.trajectory.t)} frames at {res.fps:g} fps)")
    print(f"simulation {res.sim_seconds:.1f} s, rendering {res.render_seconds:.1f} s")
    return 0


def add_commands(subparsers) -> None:
    """Register ``render`` on the main parser's subparsers."""
    p = subparsers.add_parser("render", help="simulate a design and render key frames (PNG) and a video (mp4)")
    p.add_argument("--design", default="baseline", help="'baseline' (default) or a design JSON file")
    p.add_argument("--out", default=None, help="output folder (default: renders/<design name>)")
    p.add_argument("--t-end", type=float, default=None, help="end the mission early (s)")
    p.add_argument("--fidelity", choices=("reference", "production"), default="reference")
    p.add_argument("--width", type=int, default=960, help="image width, pixels (even, for the video)")
    p.add_argument("--height", type=int, default=720, help="image height, pixels (even, for the video)")
    p.add_argument("--fps", type=float, default=20.0, help="recorded frames per second (at most 20)")
    p.add_argument("--no-video", action="store_true", help="key frames only")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_render)
