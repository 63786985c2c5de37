"""How rough the objective is at a paper-scale optimum: its fuel along single variables at a ladder of steps.

From the optimum of one comparison run (``studies/results/compare/paper/results.json``), each of
``--coords`` is moved by each of ``--steps`` (a share of the variable's range; a step past the upper
bound is taken downwards) with everything else kept, and the mission flown at the paper scale's
settings.  Where the objective were smooth, the change of the fuel would shrink in proportion to the
step; a change that stays at about 1e-5 kg from 1e-6 down is roughness: the contact sequence of net and
debris, and the fuel with it, changes with a design's last digits.  The steps up to ``--small`` give the
start's offset below its neighbours and their spread.  Missions are kept in their own store
(``--store``; not the paper store, whose counts the comparison reports), so a rerun simulates nothing.

    python benchmarks/bench_roughness.py [--run integer] [--coords v_1,m_MU] [--workers 1]

One mission of the integer-coded optimum (N_k 9) took 20-27 s of one core beside a running comparison.
Writes benchmarks/results/bench_roughness.json.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_result  # noqa: E402

STEPS = (1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 3e-2, 1e-1)


def main(argv: list[str] | None = None) -> int:
    from studies.common import get_scale
    from tnmjx.design import Design, variables
    from tnmjx.errors import DesignError
    from tnmjx.evaluate import CaptureEvaluator, EvaluateConfig

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--run", choices=("integer", "gnn"), default="integer")
    ap.add_argument("--coords", default="v_1,m_MU", help="continuous variables, comma-separated")
    ap.add_argument("--steps", default=",".join(f"{h:g}" for h in STEPS), help="shares of each range")
    ap.add_argument("--small", type=float, default=1e-5, help="steps up to this sample the roughness only")
    ap.add_argument("--results", type=Path, default=ROOT / "studies/results/compare/paper/results.json")
    ap.add_argument("--store", type=Path, default=ROOT / "benchmarks/results/bench_roughness_store.db")
    ap.add_argument("--workers", type=int, default=1)
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/bench_roughness.json")
    args = ap.parse_args(argv)

    names = [v.name for v in variables.CONTINUOUS]
    coords = args.coords.split(",")
    for c in coords:
        if c not in names:
            raise DesignError("--coords", f"unknown variable {c!r}", ", ".join(names))
    steps = sorted(float(h) for h in args.steps.split(","))
    if not all(0 < h <= 1 for h in steps):
        raise DesignError("--steps", f"{args.steps} not all in (0, 1]", "shares of a range in (0, 1]")
    res = json.loads(args.results.read_text())
    d0 = Design.from_dict(res["runs"][args.run]["best_design"])
    lo, hi = np.asarray(variables.LOWER), np.asarray(variables.UPPER)
    x0 = np.asarray(d0.vector, dtype=float)
    designs, labels = [d0], [("start", 0.0)]
    for c in coords:
        j = names.index(c)
        for h in steps:
            x = x0.copy()
            x[j] = x0[j] + h * (hi[j] - lo[j])
            if x[j] > hi[j]:
                x[j] = x0[j] - h * (hi[j] - lo[j])
            designs.append(Design(tuple(x), d0.combination))
            labels.append((c, h))

    config = EvaluateConfig(sim=get_scale("paper").sim_config(), beta=res["beta"], workers=args.workers)
    ev = CaptureEvaluator(config=config, store=args.store)
    try:
        t = time.perf_counter()
        f, _ = ev(designs)
        wall = time.perf_counter() - t
        o = ev.last
    finally:
        ev.close()
    f0 = float(f[0])
    rows = [{"coord": c, "step": h, "f": float(fi), "df": float(fi) - f0, "fuel": float(o.fuel[i]),
             "cqi": float(o.cqi[i]), "n_locked": int(o.n_locked[i]), "success": bool(o.success[i])}
            for i, ((c, h), fi) in enumerate(zip(labels, f, strict=True))]
    for r in rows:
        print(f"{r['coord']:>6} {r['step']:7.0e}  f {r['f']:.7f}  df {r['df']:+.2e}  I_CQI {r['cqi']:.3f}")
    small = np.array([r["f"] for r in rows[1:] if r["step"] <= args.small])
    summary = {"run": args.run, "combination": int(d0.combination), "f0": f0, "small": args.small,
               "n_small": int(small.size),
               "offset_below_small": float(small.mean() - f0) if small.size else None,
               "std_small": float(small.std(ddof=1)) if small.size > 1 else None,
               "max_abs_df_up_to_1e-3": float(max(abs(r["df"]) for r in rows[1:] if r["step"] <= 1e-3))}
    print(json.dumps(summary, indent=1))
    write_result(args.out, {"summary": summary, "rows": rows, "missions": len(designs), "wall_s": wall,
                            "settings": {"coords": coords, "steps": steps, "results": str(args.results)}})
    return 0


if __name__ == "__main__":
    sys.exit(main())
