"""Wall time of the main job: the model family and the default study, from a fresh workspace.

``make run`` (``tnmjx main``) writes and validates the 12 shape models, then
runs the default pipeline (baseline, survey, training, compare, table) at
``quick`` scale.  This script runs the same steps in a temporary workspace
(nothing under ``studies/results`` or ``renders`` is touched, and no store is
reused, so every mission is simulated) and times each one:

  - ``models``: :func:`tnmjx.model.validate.write_models`;
  - one entry per study: its ``run(ws, budget)``, with ``missions_stored``,
    the rows it added to the evaluation store (the missions it simulated
    through the evaluator; the baseline capture and the renders simulate
    with a recorded trajectory, outside the store, and are not counted);
  - ``total_s`` against the 15-minute target of the main job.

With ``--workers 1,2`` it repeats the pipeline once per worker count, each in
a fresh workspace on the same seeds, and reports the ratio of the totals.
One run per worker count: a run takes minutes and its studies are
minute-long themselves, so the figures are single measurements, with the
1-minute load average before and after each run as the guard against a
busy machine.

Usage::

    python benchmarks/bench_studies.py [--scale quick] [--workers 1] [--out benchmarks/results/bench_studies.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import sqlite3
import tempfile
import time
from pathlib import Path

from _common import load_average, write_result

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 15 * 60.0


def _store_rows(state: Path) -> int:
    """Rows of every evaluation store under ``state`` (0 where there is none yet)."""
    total = 0
    for db in state.rglob("*.db"):
        with sqlite3.connect(db) as con:
            try:
                total += con.execute("SELECT COUNT(*) FROM evaluations").fetchone()[0]
            except sqlite3.OperationalError:
                pass
    return total


def pipeline(scale: str, workers: int, root: Path) -> dict:
    """Run the main job's steps in workspace ``root``; per-step wall times."""
    import studies
    from studies.common import Budget, Workspace, get_scale
    from tnmjx.model.validate import write_models

    ws = Workspace(get_scale(scale), root / "results", root / "renders", workers, None, False)
    steps = []
    load_before = load_average()
    t_all = time.perf_counter()
    t = time.perf_counter()
    write_models(root / "models", progress=False)
    steps.append({"step": "models", "wall_s": time.perf_counter() - t})
    for name in studies.PIPELINES["default"]:
        rows = _store_rows(ws.results)
        t = time.perf_counter()
        res = studies.module(name).run(ws, Budget(None))
        steps.append({"step": name, "wall_s": time.perf_counter() - t, "complete": bool(res.get("complete")),
                      "progress": res.get("progress", ""), "missions_stored": _store_rows(ws.results) - rows})
        print(f"  workers {workers}: {name:<9s} {steps[-1]['wall_s']:7.1f} s  "
              f"{steps[-1]['missions_stored']:4d} missions stored  {steps[-1]['progress']}", flush=True)
    total = time.perf_counter() - t_all
    return {"workers": workers, "scale": scale, "steps": steps, "total_s": total,
            "meets_target": total <= TARGET_S,
            "load_average_1min": {"before": load_before, "after": load_average()}}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", default="quick", choices=("smoke", "quick", "paper"))
    ap.add_argument("--workers", default="1", help="comma-separated worker counts, one pipeline each")
    ap.add_argument("--keep", type=Path, default=None, help="keep the workspaces under this folder")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_studies.json"))
    args = ap.parse_args()
    out = {"python": platform.python_version(), "cpu_count": os.cpu_count(), "target_s": TARGET_S,
           "note": "one run per worker count, fresh workspace each (every mission simulated)", "runs": []}
    for workers in (int(v) for v in args.workers.split(",")):
        if args.keep is not None:
            root = args.keep / f"workers_{workers}"
            root.mkdir(parents=True, exist_ok=True)
            out["runs"].append(pipeline(args.scale, workers, root))
        else:
            with tempfile.TemporaryDirectory(prefix="tnmjx-bench-") as tmp:
                out["runs"].append(pipeline(args.scale, workers, Path(tmp)))
        r = out["runs"][-1]
        print(f"workers {workers}: total {r['total_s'] / 60:.1f} min (target {TARGET_S / 60:.0f} min)", flush=True)
    if len(out["runs"]) > 1:
        base = out["runs"][0]["total_s"]
        for r in out["runs"]:
            r["ratio_to_first"] = base / r["total_s"]
    write_result(args.out, out)


if __name__ == "__main__":
    main()
