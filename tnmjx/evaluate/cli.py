"""Subcommands ``evaluate``, ``sample`` and ``store`` of the ``tnmjx`` command.

:func:`add_commands` registers them on the main parser's subparsers; each
handler returns an exit code and raises :class:`~tnmjx.errors.TnmjxError`
(printed by the main CLI) for bad input.

    tnmjx sample 256 --method sobol --vary L_net,L_ct,combination --out designs.csv
    tnmjx evaluate designs.csv --store study.db          # resumable: re-run after a crash
    tnmjx store export --store study.db --format parquet --out study.parquet
"""

from __future__ import annotations

from tnmjx.errors import DesignError

DEFAULT_STORE = "study.db"


def _sim_config(args):
    from tnmjx.model import ModelConfig
    from tnmjx.sim import FIDELITIES, MissionConfig, SimConfig, load_config

    if args.config is not None:
        mission, fidelity = load_config(args.config)
    else:
        mission, fidelity = MissionConfig(), FIDELITIES[args.fidelity]
    if args.t_end is not None:
        if not args.t_end > 0:
            raise DesignError("--t-end", f"value {args.t_end!r} must be positive", "> 0 s")
        mission = mission.shortened(args.t_end)
    if args.engine == "mjx":
        return SimConfig.mjx(mission=mission, fidelity=fidelity)
    return SimConfig(engine=args.engine, mission=mission, fidelity=fidelity, model=ModelConfig())


def _cmd_evaluate(args) -> int:
    from tnmjx.evaluate.csvio import read_designs
    from tnmjx.evaluate.evaluator import EvaluateConfig, evaluate
    from tnmjx.evaluate.objective import BETA_DEFAULT
    from tnmjx.evaluate.store import Store

    designs = read_designs(args.designs)  # every row is checked before the store is opened
    config = EvaluateConfig(sim=_sim_config(args), beta=BETA_DEFAULT if args.beta is None else args.beta,
                            max_batch=args.max_batch, workers=args.workers, scheduler=args.scheduler,
                            progress=not args.quiet)
    with Store(args.store) as store:
        res = evaluate(designs, config=config, store=store)
        n_stored = len(store)
    if args.out is not None:
        from tnmjx.fileio import write_csv_atomic

        header = ["index", *res.row(0)]
        body = ([i, *(repr(v) if isinstance(v, float) else v for v in res.row(i).values())] for i in range(len(res)))
        write_csv_atomic(args.out, [header, *body])
    n_reused = int(res.cached.sum())
    print(f"{len(res)} designs: {res.simulated} simulated, {n_reused} from the store, "
          f"{len(res) - n_reused - res.simulated} duplicates; {int(res.success.sum())} successful captures")
    if len(res):
        best = int(res.objective.argmin())
        print(f"best objective {res.objective[best]:.5g} (design {best}, fuel {res.fuel[best]:.4g} kg, "
              f"I_CQI {res.cqi[best]:.3g}, N_L {res.n_locked[best]})")
    print(f"store {args.store}: {n_stored} evaluations")
    return 0


def _parse_combinations(text: str | None):
    if text is None:
        return None
    out = []
    for part in text.split(","):
        part = part.strip()
        try:
            if "-" in part:
                a, b = (int(s) for s in part.split("-", 1))
                out.extend(range(a, b + 1))
            else:
                out.append(int(part))
        except ValueError:
            raise DesignError("--combinations", f"cannot read {part!r}", "e.g. '1-36,40'") from None
    return out


def _cmd_sample(args) -> int:
    from tnmjx.design import baseline, variables
    from tnmjx.evaluate.csvio import write_designs
    from tnmjx.evaluate.sample import sample

    base = baseline()
    changes = {}
    for item in args.fix or []:
        name, sep, value = item.partition("=")
        name = name.strip()
        if not sep:
            raise DesignError("--fix", f"{item!r} is not NAME=VALUE", "NAME=VALUE, e.g. L_net=22")
        if name not in (*variables.NAMES, "combination"):
            raise DesignError("--fix", f"unknown variable {name!r}", ", ".join((*variables.NAMES, "combination")))
        try:
            changes[name] = int(value) if name == "combination" else float(value)
        except ValueError:
            raise DesignError(name, f"not a number: {value!r}") from None
    if changes:
        base = base.replace(**changes)
    vary = None if args.vary is None else [v.strip() for v in args.vary.split(",") if v.strip()]
    designs = sample(args.n, method=args.method, seed=args.seed, vary=vary, base=base,
                     combinations=_parse_combinations(args.combinations), levels=args.levels)
    write_designs(args.out, designs)
    print(f"{len(designs)} designs ({args.method}) written to {args.out}")
    return 0


def _cmd_store_export(args) -> int:
    from tnmjx.evaluate.objective import BETA_DEFAULT, ObjectiveConfig
    from tnmjx.evaluate.store import Store

    with Store(args.store, readonly=True) as store:
        n = store.export(args.out, args.format,
                         ObjectiveConfig(beta=BETA_DEFAULT if args.beta is None else args.beta))
    print(f"{n} evaluations written to {args.out} ({args.format})")
    return 0


def _cmd_store_info(args) -> int:
    from tnmjx.evaluate.store import Store

    with Store(args.store, readonly=True) as store:
        rows = store.rows(("success", "failure", "wall_time"))
        batches = store.batches()
        print(f"store {args.store}: {len(rows)} evaluations in {len(batches)} batches, "
              f"{sum(r['success'] for r in rows)} successes, "
              f"{sum(r['failure'] != 'none' for r in rows)} tension/numerical failures, "
              f"{sum(b['wall_time'] or 0.0 for b in batches):.1f} s simulated; integrity {store.integrity_check()}")
    return 0


def add_commands(subparsers) -> None:
    """Register ``evaluate``, ``sample`` and ``store`` on an argparse subparsers object."""
    from tnmjx.evaluate.sample import SAMPLERS

    p = subparsers.add_parser("evaluate", help="evaluate the designs of a CSV file into a store (resumable)")
    p.add_argument("designs", help="CSV of designs (as `tnmjx sample` writes)")
    p.add_argument("--store", default=DEFAULT_STORE, help=f"SQLite store (default: {DEFAULT_STORE})")
    p.add_argument("--config", default=None, help="TOML with [mission] and [fidelity] tables")
    p.add_argument("--fidelity", choices=("production", "reference"), default="reference")
    p.add_argument("--engine", choices=("auto", "mujoco", "mjx"), default="auto",
                   help="simulator engine (default auto: the C engine on a CPU, MJX on a GPU)")
    p.add_argument("--t-end", type=float, default=None, help="shortened mission ending at this time, s")
    p.add_argument("--workers", type=int, default=1, help="local Dask worker processes (default 1: none)")
    p.add_argument("--scheduler", default=None, help="Dask scheduler address of a running cluster")
    p.add_argument("--max-batch", type=int, default=32, help="missions per simulator call at most (32)")
    p.add_argument("--beta", type=float, default=None, help="failure offset of the objective, kg")
    p.add_argument("--out", default=None, help="also write the results, in input order, to this CSV")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.set_defaults(func=_cmd_evaluate)

    p = subparsers.add_parser("sample", help="write N sampled designs to a CSV file")
    p.add_argument("n", type=int, help="number of designs (an upper bound for --method grid)")
    p.add_argument("--method", choices=SAMPLERS, default="sobol")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--vary", default=None, help="comma-separated dimensions to vary (default: all, with combination)")
    p.add_argument("--fix", action="append", metavar="NAME=VALUE",
                   help="value of a fixed dimension (default: the baseline design's)")
    p.add_argument("--combinations", default=None, help="combinations to draw from, e.g. '1-36,40' (default all)")
    p.add_argument("--levels", type=int, default=None, help="grid points per variable")
    p.add_argument("--out", default="designs.csv", help="output CSV (default: designs.csv)")
    p.set_defaults(func=_cmd_sample)

    p = subparsers.add_parser("store", help="inspect or export an evaluation store")
    sub = p.add_subparsers(dest="store_command", required=True)
    q = sub.add_parser("export", help="write every evaluation to Parquet or CSV")
    q.add_argument("--store", default=DEFAULT_STORE, help=f"SQLite store (default: {DEFAULT_STORE})")
    q.add_argument("--format", choices=("parquet", "csv"), default="parquet")
    q.add_argument("--out", required=True, help="output file")
    q.add_argument("--beta", type=float, default=None, help="failure offset of the exported objective, kg")
    q.set_defaults(func=_cmd_store_export)
    q = sub.add_parser("info", help="counts, timings and integrity of a store")
    q.add_argument("--store", default=DEFAULT_STORE, help=f"SQLite store (default: {DEFAULT_STORE})")
    q.set_defaults(func=_cmd_store_info)

