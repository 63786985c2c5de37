"""Why paper-scale missions cost what they do: the stable physics step against the thread radius,
and the paper store's wall time and step per mission, by study and N_k.

Each design steps at ``tnmjx.sim.mission.stable_timestep`` (times the fidelity's safety factor).
This computes that bound for the baseline design at the thread radii r_thread = 0.5, 1.0 and 1.5 mm
(:func:`stable_timestep` is the one definition), then reads the paper evaluation store (read-only) for the medians
the README quotes: the survey's missions (the first ``--n-dataset`` rows) and the comparison's (the
rest), and the comparison's mean wall time a mission by N_k and n_sub (physics steps per control
period, from the store's batches table).  Nothing is simulated; it takes seconds.

    python benchmarks/bench_step_bound.py [--store studies/results/state/paper/store.db]

Writes benchmarks/results/bench_step_bound.json.
"""

from __future__ import annotations

import argparse
import sqlite3
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _common import write_result  # noqa: E402

from studies.common import SCALES  # noqa: E402


def step_bound() -> list[dict]:
    from tnmjx.design.design import baseline
    from tnmjx.design.variables import INDEX, LOWER, UPPER
    from tnmjx.model.fields import build_shape, design_model
    from tnmjx.sim.mission import stable_timestep

    d0 = baseline()
    sm = build_shape(d0.shape)
    i = INDEX["r_thread"]
    out = []
    for r in (LOWER[i], d0.x[i], UPPER[i]):
        r = float(r)
        m, _ = design_model(sm, d0.replace(r_thread=r))
        dt = stable_timestep(m, sm.index)
        out.append({"r_thread_m": r, "stable_step_s": dt})
        print(f"r_thread {r * 1e3:.1f} mm: stable step {dt:.3e} s")
    return out


def store_medians(path: Path, n_dataset: int) -> dict:
    from tnmjx.design.catalogue import K_CLS_RANGES
    from tnmjx.design.variables import INDEX, LOWER
    from tnmjx.sim.config import MissionConfig

    # r_thread "at the lower bound": within 1 um of it
    r_min, t_end, nk_max = LOWER[INDEX["r_thread"]], MissionConfig().timeline.t_end, max(K_CLS_RANGES)
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as con:
        rows = np.array(con.execute("SELECT rowid, N_k, wall_time, timestep, r_thread FROM evaluations").fetchall(),
                        dtype=float)
    out = {}
    for study, sel in (("survey", rows[:, 0] <= n_dataset), ("compare", rows[:, 0] > n_dataset)):
        part = rows[sel]
        out[study] = {"missions": int(len(part)), "share_r_thread_min": float(np.mean(part[:, 4] < r_min + 1e-6)),
                      f"share_N_k_{nk_max}": float(np.mean(part[:, 1] == nk_max)), "by_N_k": {}}
        for nk in K_CLS_RANGES:
            q = part[part[:, 1] == nk]
            if len(q):
                out[study]["by_N_k"][str(nk)] = {"missions": int(len(q)), "median_wall_s": float(np.median(q[:, 2])),
                                                 "median_step_s": float(np.median(q[:, 3])),
                                                 "median_steps": float(np.median(t_end / q[:, 3]))}
                print(f"{study} N_k {nk}: {len(q)} missions, median {np.median(q[:, 2]):.1f} s, "
                      f"step {np.median(q[:, 3]):.2e} s")
    return out


def store_by_n_sub(path: Path, n_dataset: int, min_missions: int = 5) -> list[dict]:
    """The comparison's missions grouped by N_k and n_sub: count, mean and median wall time a mission."""
    with sqlite3.connect(f"file:{path}?mode=ro", uri=True) as con:
        rows = con.execute("SELECT e.N_k, b.n_sub, e.wall_time FROM evaluations e JOIN batches b USING (batch_id) "
                           "WHERE e.rowid > ?", (n_dataset,)).fetchall()
    groups: dict[tuple[int, int], list[float]] = {}
    for nk, n_sub, wall in rows:
        groups.setdefault((int(nk), int(n_sub)), []).append(float(wall))
    out = []
    for (nk, n_sub), walls in sorted(groups.items()):
        if len(walls) >= min_missions:
            out.append({"N_k": nk, "n_sub": n_sub, "missions": len(walls), "mean_wall_s": float(np.mean(walls)),
                        "median_wall_s": float(np.median(walls))})
            print(f"compare N_k {nk} n_sub {n_sub}: {len(walls)} missions, mean {np.mean(walls):.1f} s")
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", type=Path, default=Path("studies/results/state/paper/store.db"))
    paper = SCALES["paper"]
    ap.add_argument("--n-dataset", type=int, default=paper.survey_subgraphs * paper.survey_nodes,
                    help="the survey's missions, first in the store (default: the paper scale's data set)")
    ap.add_argument("--out", type=Path, default=Path(__file__).resolve().parent / "results" / "bench_step_bound.json")
    args = ap.parse_args()
    data = {"baseline_step_bound": step_bound()}
    if args.store.is_file():
        data["paper_store"] = {"path": str(args.store), "n_dataset": args.n_dataset,
                               **store_medians(args.store, args.n_dataset),
                               "compare_by_N_k_n_sub": store_by_n_sub(args.store, args.n_dataset)}
    write_result(args.out, data)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
