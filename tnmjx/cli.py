"""The ``tnmjx`` command.

Subcommands:
    models   write the 12 net-shape models to a folder and validate them
    main     the default job run by ``make run``
    design   print a design (``baseline`` or a JSON file) as a table
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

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


def _cmd_main(args) -> int:
    from tnmjx.design import N_COMBINATIONS, N_CONTINUOUS, baseline
    from tnmjx.model.validate import format_reports, write_models

    print("tnmjx: design space and model family")
    print(f"  {N_CONTINUOUS} continuous variables, {N_COMBINATIONS} combinations "
          "(5 thrusters x 3 materials x 12 net shapes)")
    b = baseline()
    print(f"  baseline design: combination {b.combination} ({b.shape.name}), L_net {b['L_net']} m")
    reports = write_models(args.out, mjx_step=True, progress=True)
    print(format_reports(reports))
    print(f"\nall {len(reports)} shape models compile in MuJoCo {__import__('mujoco').__version__}, "
          f"take a finite mj_step and a finite jitted mjx.step; written to {Path(args.out).resolve()}")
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

    p = sub.add_parser("main", help="the default job (make run)")
    p.add_argument("--out", default="models")
    p.set_defaults(func=_cmd_main)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except TnmjxError as exc:
        print(f"tnmjx: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
