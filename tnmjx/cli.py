"""The ``tnmjx`` command.

Subcommands:
    models   write the 12 net-shape models to a folder and validate them
    design   print a design (``baseline`` or a JSON file) as a table
    simulate simulate the capture mission of a design and print the outcome
    sample   write N designs to CSV (Sobol, Latin hypercube, random or grid)
    evaluate evaluate a CSV of designs into a store (cached, resumable)
    store    export or describe an evaluation store
    train    train the GNN-NavCo recommender on a subgraph data set
    render   simulate a design and write key frames (PNG) and a video (mp4)
    study    run a study of the studies/ package (or a pipeline) and write its report
    main     the main job: model family + the default study
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import NoReturn

from tnmjx.command import exit_process, run_command
from tnmjx.errors import TnmjxError


def _cmd_models(args) -> int:
    from tnmjx.model.validate import format_reports, write_models

    reports = write_models(args.out, mjx_step=args.mjx_step, progress=not args.quiet)
    print(format_reports(reports))
    print(f"\n{len(reports)} shape models written to {Path(args.out).resolve()}")
    return 0


def _load_design(spec: str):
    from tnmjx.design import Design, baseline

    if spec == "baseline":
        return baseline()
    try:
        text = Path(spec).read_text()
    except OSError as exc:
        raise TnmjxError(f"design: cannot read {spec!r}: {exc}") from None
    return Design.from_json(text)


def _cmd_design(args) -> int:
    from tnmjx.design import variables

    d = _load_design(args.design)
    for var, value in zip(variables.CONTINUOUS, d.x, strict=True):
        flag = "  (outside optimization bounds)" if var.name in d.bounds_exempt else ""
        print(f"{var.name:<9} {value:>10.5g} {var.unit:<4} in {var.allowed}{flag}")
    c = d.combo
    print(f"combination {c.index}: thruster {c.thruster.number} (F_max {c.thruster.F_max} N, I_sp {c.thruster.I_sp} s,"
          f" m_T {c.thruster.m_T} kg), material {c.material.number} (E {c.material.E / 1e9:g} GPa,"
          f" rho {c.material.rho:g} kg/m^3), N_k {c.shape.n_k}, K_cls {c.shape.k_cls:+d}")
    return 0


def format_outcome(design, out, i: int = 0) -> str:
    """A plain-text outcome table of rollout ``i``."""
    r = out.row(i)
    lines = [
        f"design            combination {design.combination} ({design.shape.name})",
        f"success           {r['success']}",
        f"fuel              {r['fuel']:.5f} kg",
        f"I_CQI             {r['cqi']:.4f}   (V_n {r['V_n']:.1f} m^3, S_n {r['S_n']:.1f} m^2, q_n {r['q_n']:.3f} m)",
        f"locked segments   {r['n_locked']} / 12",
        f"failure           {r['failure']}" + (f" at {r['failure_time']:.2f} s (thread {r['failed_thread']})"
                                               if r['failure'] != "none" else ""),
        f"debris inside     {r['inside']}",
        f"first contact     {r['first_contact']:.3f} s",
        # + 0.0: a thread never pulled peaks at -0.0 (minus its zero force), shown as 0.0
        "peak tension      " + ", ".join(f"{c} {r['peak_' + c] + 0.0:.1f} N"
                                         for c in ("net", "corner", "closing", "tether")),
        f"time step         {out.timestep:.3g} s, wall {out.wall_time:.1f} s",
    ]
    return "\n".join(lines)


def _cmd_simulate(args) -> int:
    from tnmjx.design import reference_scenario
    from tnmjx.model import ModelConfig
    from tnmjx.sim import FIDELITIES, MissionConfig, SimConfig, simulate

    design = _load_design(args.design)
    mission = MissionConfig() if args.t_end is None else MissionConfig().shortened(args.t_end)
    fidelity = FIDELITIES[args.fidelity]
    if args.engine == "mjx":
        config = SimConfig.mjx(mission=mission, fidelity=fidelity)
    else:
        config = SimConfig(engine="mujoco", mission=mission, fidelity=fidelity, model=ModelConfig())
    out = simulate(design.shape, [design], reference_scenario(), config, progress=not args.quiet)
    print(format_outcome(design, out))
    return 0


def main_workers(cores: int | None = None) -> int:
    """The main job's default evaluator workers: two where there are two cores or more, else one.

    A quick-scale study simulates a few designs at a time, mostly in batches of one
    (each design steps at its own stable step), which the in-process C engine runs on
    one core; two worker processes run two batches at once.  More than two rarely
    find work at that scale (``benchmarks/bench_studies.py --workers 1,2`` measures it).
    """
    cores = cores if cores is not None else (os.cpu_count() or 1)
    return 2 if cores >= 2 else 1


def _cmd_main(args) -> int:
    """The main job: the model family, then the default study (baseline capture + quick optimizer comparison)."""
    import studies
    from studies.cli import summary
    from studies.common import Budget, Workspace, get_scale, resolve_workers
    from tnmjx.design import N_COMBINATIONS, N_CONTINUOUS, baseline
    from tnmjx.model.validate import format_reports, write_models

    workers = resolve_workers(args.workers)
    print("tnmjx: design space and model family")
    print(f"  {N_CONTINUOUS} continuous variables, {N_COMBINATIONS} combinations "
          "(5 thrusters x 3 materials x 12 net shapes)")
    b = baseline()
    print(f"  baseline design: combination {b.combination} ({b.shape.name}), L_net {b['L_net']} m")
    reports = write_models(args.out, mjx_step=args.mjx_step, progress=True)
    print(format_reports(reports))
    print(f"\nall {len(reports)} shape models compile in MuJoCo {__import__('mujoco').__version__} and take a "
          f"finite mj_step; written to {Path(args.out).resolve()}")

    ws = Workspace(get_scale(args.scale), workers=workers)
    budget = Budget(args.budget_minutes)
    print(f"\nthe default study at scale {args.scale}: baseline capture, survey, GNN training, optimizer comparison, "
          f"design table, renders ({workers} evaluator worker{'s' if workers > 1 else ''})")
    results = studies.run("default", ws, budget)
    print(summary(f"default study ({budget.elapsed / 60:.1f} min)", results, ws, reports=False))
    base = results[0]
    if base.get("complete"):
        o = base["outcome"]
        print(f"\nbaseline: success {o['success']}, fuel {o['fuel']:.5f} kg, I_CQI {o['cqi']:.3f}, "
              f"N_L {o['n_locked']}/12")
    print(f"reports: {ws.results}/<study>/{args.scale}/report.md; renders: {ws.renders}/{args.scale}/")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="tnmjx", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("models", help="write and validate the 12 net-shape models")
    p.add_argument("--out", default="models", help="output folder (default: models)")
    p.add_argument("--mjx-step", action="store_true", help="also take one jitted mjx.step per model (slow)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_models)

    p = sub.add_parser("design", help="print a design")
    p.add_argument("design", help="'baseline' or a design JSON file")
    p.set_defaults(func=_cmd_design)

    p = sub.add_parser("simulate", help="simulate the capture mission of a design")
    p.add_argument("--design", default="baseline", help="'baseline' (default) or a design JSON file")
    p.add_argument("--engine", choices=("mujoco", "mjx"), default="mujoco")
    p.add_argument("--fidelity", choices=("reference", "production"), default="reference")
    p.add_argument("--t-end", type=float, default=None, help="end the mission early (s)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_simulate)

    from tnmjx.evaluate.cli import add_commands as add_evaluate_commands
    from tnmjx.recommend.cli import add_commands as add_recommend_commands
    from tnmjx.render.cli import add_commands as add_render_commands

    add_evaluate_commands(sub)
    add_recommend_commands(sub)
    add_render_commands(sub)

    from studies.cli import add_commands as add_study_commands

    add_study_commands(sub)

    p = sub.add_parser("main", help="the default job (make run): model family + the default study")
    p.add_argument("--out", default="models", help="where the shape models are written")
    p.add_argument("--scale", default="quick", choices=("smoke", "quick", "paper"), help="scale of the default study")
    p.add_argument("--budget-minutes", type=float, default=None, help="stop the study cleanly after this long")
    from studies.common import WORKERS_HELP, workers_arg

    p.add_argument("--workers", type=workers_arg, default="auto", help=WORKERS_HELP)
    p.add_argument("--mjx-step", action="store_true", help="also take one jitted mjx.step per model (slow)")
    p.set_defaults(func=_cmd_main)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    # every finished batch is committed to the evaluation store and every finished iteration to its
    # checkpoint, so a command stopped by Ctrl-C or SIGTERM resumes: only the batches in flight are lost
    return run_command("tnmjx", lambda: args.func(args))


def entry(argv: list[str] | None = None) -> NoReturn:
    """The ``tnmjx`` program: :func:`main`, ended by :func:`tnmjx.command.exit_process`."""
    exit_process(main(argv))


if __name__ == "__main__":
    entry()
