"""Rollout threads per Dask worker: shared-out cores against every worker taking all of them.

A local cluster of W single-threaded worker processes on C cores used to
let each worker's C engine start C rollout threads (``SimConfig.nthread=None``),
W x C threads on C cores.  Workers of a local cluster now cap it at
``cores // workers`` (:func:`tnmjx.evaluate.dask_backend.local_nthread`).
This script measures what the cap is worth, on one warm cluster:

  - designs: ``--n`` baseline-shape designs that differ in aiming offsets and
    speeds (one physics step for all, so every batch is full:
    ``--max-batch``, default 4);
  - mission: the reference mission cut at ``--t-end`` (default 4 s), at
    ``--fidelity`` (default ``reference``, the studies' fidelity);
  - cluster: ``--workers`` (default 2) worker processes, one Dask thread each
    (:func:`tnmjx.evaluate.dask_backend.local_cluster`, as the evaluator builds it),
    started once and warmed (JIT and shape models) before timing;
  - passes alternate capped (``nthread = cores // workers``) and uncapped
    (``nthread = cores``), each into a fresh store, ``--repeat`` times each;
    the medians of their wall times and of the summed batch times are
    compared, and the stored outcomes of the two are checked to be identical
    (threads change the speed, never a result).

Writes benchmarks/results/bench_dask_threads.json.

    python benchmarks/bench_dask_threads.py [--n 16] [--t-end 4] [--fidelity reference] [--repeat 5]
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from _common import load_average, write_result

from tnmjx.design import baseline
from tnmjx.evaluate import EvaluateConfig, Store, evaluate
from tnmjx.evaluate.dask_backend import local_cluster, local_nthread
from tnmjx.sim import PRODUCTION, REFERENCE, MissionConfig, SimConfig

OUT = Path(__file__).resolve().parent / "results" / "bench_dask_threads.json"


def designs(n: int):
    b = baseline()
    return [b.replace(dx_1=-4.0 + 0.2 * i, dy_2=-2.0 + 0.1 * (i % 37), v_3=0.05 * (i % 23)) for i in range(n)]


def one_pass(ds, sim, address, max_batch, folder, tag):
    cfg = EvaluateConfig(sim=sim, max_batch=max_batch, scheduler=address)
    with Store(Path(folder) / f"{tag}.db") as st:
        t0 = time.perf_counter()
        res = evaluate(ds, config=cfg, store=st)
        wall = time.perf_counter() - t0
        batch_s = sum(b["wall_time"] for b in st.batches())
    assert res.simulated == len(ds), (res.simulated, len(ds))
    return wall, batch_s, res


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=16)
    ap.add_argument("--t-end", type=float, default=4.0)
    ap.add_argument("--fidelity", choices=("reference", "production"), default="reference")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--max-batch", type=int, default=4)
    ap.add_argument("--repeat", type=int, default=5)
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    from distributed import Client

    cores = os.cpu_count() or 1
    capped_n = local_nthread(args.workers, cores)
    fidelity = {"reference": REFERENCE, "production": PRODUCTION}[args.fidelity]
    base = SimConfig(mission=MissionConfig().shortened(args.t_end), fidelity=fidelity)
    sims = {"capped": dataclasses.replace(base, nthread=capped_n),
            "uncapped": dataclasses.replace(base, nthread=cores)}
    ds = designs(args.n)
    load_before = load_average()
    times = {k: [] for k in sims}
    batch = {k: [] for k in sims}
    with (local_cluster(args.workers) as cluster,
          Client(cluster),
          tempfile.TemporaryDirectory() as folder):
        address = cluster.scheduler_address
        ref = {}
        for name, sim in sims.items():  # warm-up: compile and build on every worker
            _, _, ref[name] = one_pass(ds, sim, address, args.max_batch, folder, f"warm-{name}")
            print(f"warm-up {name} done")
        assert (ref["capped"].fuel == ref["uncapped"].fuel).all(), "thread count changed an outcome"
        for r in range(args.repeat):
            for name, sim in (sims.items() if r % 2 == 0 else reversed(sims.items())):
                wall, batch_s, res = one_pass(ds, sim, address, args.max_batch, folder, f"{name}-{r}")
                assert (res.fuel == ref[name].fuel).all()
                times[name].append(wall)
                batch[name].append(batch_s)
                print(f"{name:9s} pass {r}: {wall:7.2f} s wall, {batch_s:7.2f} s in batches")
    med = {k: statistics.median(v) for k, v in times.items()}
    result = {
        "what": "Dask local cluster: C-engine threads per worker, cores // workers vs all cores",
        "machine": {"cores": cores, "platform": platform.platform(), "python": platform.python_version()},
        "settings": {"n": args.n, "t_end_s": args.t_end, "fidelity": args.fidelity, "workers": args.workers,
                     "max_batch": args.max_batch,
                     "repeat": args.repeat, "nthread_capped": capped_n, "nthread_uncapped": cores},
        "wall_s": times, "batch_s": batch,
        "median_wall_s": med,
        "median_batch_s": {k: statistics.median(v) for k, v in batch.items()},
        "uncapped_over_capped": med["uncapped"] / med["capped"],
        "missions_per_min": {k: 60 * args.n / v for k, v in med.items()},
        "outcomes_identical": True,
        "load_average": {"before": load_before, "after": load_average()},
    }
    print(f"median wall: capped {med['capped']:.2f} s, uncapped {med['uncapped']:.2f} s "
          f"(uncapped / capped = {result['uncapped_over_capped']:.3f})")
    write_result(args.out, result)


if __name__ == "__main__":
    main()
