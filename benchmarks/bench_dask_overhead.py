"""Dask's own bookkeeping on a local cluster: Dask's defaults against tnmjx's settings.

A local cluster (:func:`tnmjx.evaluate.dask_backend.local_cluster`) runs
the scheduler in the coordinating process and one worker process per
worker.  Each of them has an event loop with periodic callbacks (the
event-loop tick, the system monitor, the workers' memory monitor) and each
worker a statistical profiler; on a 2-core machine whatever they take is
taken from the simulations.  ``LOCAL_CLUSTER_CONFIG`` makes them rarer.
This script measures both ways, alternating, ``--repeat`` times each:

  - ``idle``: a fresh cluster of ``--workers`` workers, left idle for
    ``--seconds``; the CPU time (user + system) of the coordinating process
    and of every worker process over that time, as a share of one core;
  - ``busy`` (with ``--busy``): on a fresh, warmed cluster, ``--tasks`` tasks that
    each spin for ``--task-cpu`` s of their own thread's CPU time; the
    wall time to finish them all, so the bookkeeping shows as the time the
    tasks wait for a core.  The spin is pure Python, not a simulation: it
    measures the cluster, not tnmjx's physics.

"defaults" is Dask's configuration as installed; "tnmjx" is the same with
``LOCAL_CLUSTER_CONFIG`` applied, as the evaluator's local cluster runs.

Writes benchmarks/results/bench_dask_overhead.json.

    python benchmarks/bench_dask_overhead.py [--workers 2] [--seconds 30] [--repeat 3] [--busy]
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from pathlib import Path
from unittest import mock

import psutil
from _common import load_average, write_result

from tnmjx.evaluate import dask_backend
from tnmjx.evaluate.dask_backend import LOCAL_CLUSTER_CONFIG, local_cluster

OUT = Path(__file__).resolve().parent / "results" / "bench_dask_overhead.json"
SETTINGS = {"defaults": {}, "tnmjx": dict(LOCAL_CLUSTER_CONFIG)}


def _cpu(proc: psutil.Process) -> float:
    t = proc.cpu_times()
    return t.user + t.system


def _cluster(name: str, workers: int):
    """A local cluster as the evaluator builds it, with ``SETTINGS[name]`` as its Dask settings."""
    with mock.patch.dict(dask_backend.LOCAL_CLUSTER_CONFIG, SETTINGS[name], clear=True):
        return local_cluster(workers)


def idle_pass(name: str, workers: int, seconds: float) -> dict:
    """Share of one core that the coordinator and each worker process take while idle."""
    from distributed import Client

    with _cluster(name, workers) as cluster, Client(cluster):
        time.sleep(3.0)  # let start-up finish
        me = psutil.Process()
        kids = [p for p in me.children(recursive=True) if "resource_tracker" not in " ".join(p.cmdline())]
        before = [_cpu(me)] + [_cpu(p) for p in kids]
        t0 = time.perf_counter()
        time.sleep(seconds)
        after = [_cpu(me)] + [_cpu(p) for p in kids]
        span = time.perf_counter() - t0
    shares = [(b - a) / span for a, b in zip(before, after, strict=True)]
    return {"coordinator": shares[0], "workers": shares[1:], "total": sum(shares)}


def _spin(cpu_seconds: float) -> float:
    """Spin until this thread has used ``cpu_seconds`` of CPU time; return the wall time it took."""
    t0, c0 = time.perf_counter(), time.thread_time()
    x = 0
    while time.thread_time() - c0 < cpu_seconds:
        for i in range(10_000):
            x += i
    return time.perf_counter() - t0


def busy_pass(client, tasks: int, task_cpu: float) -> float:
    t0 = time.perf_counter()
    futures = [client.submit(_spin, task_cpu, pure=False) for _ in range(tasks)]
    client.gather(futures)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seconds", type=float, default=30.0, help="idle span measured per pass")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--busy", action="store_true", help="also time CPU-bound tasks on the cluster")
    ap.add_argument("--tasks", type=int, default=8)
    ap.add_argument("--task-cpu", type=float, default=3.0, help="CPU seconds each busy task spins")
    ap.add_argument("--out", default=str(OUT))
    args = ap.parse_args()
    from distributed import Client

    load_before = load_average()
    idle = {k: [] for k in SETTINGS}
    for r in range(args.repeat):
        for name in (SETTINGS if r % 2 == 0 else reversed(list(SETTINGS))):
            res = idle_pass(name, args.workers, args.seconds)
            idle[name].append(res)
            shares = ", ".join(f"{100 * w:.1f} %" for w in res["workers"])
            print(f"idle {name:8s} pass {r}: coordinator {100 * res['coordinator']:.1f} %, workers {shares} "
                  f"of a core; total {100 * res['total']:.1f} %")
    med_idle = {k: statistics.median(p["total"] for p in v) for k, v in idle.items()}
    result = {
        "what": "Dask local cluster bookkeeping: CPU share while idle (and wall time of CPU-bound tasks), "
                "Dask defaults vs tnmjx.evaluate.dask_backend.LOCAL_CLUSTER_CONFIG",
        "machine": {"cores": os.cpu_count(), "platform": platform.platform(), "python": platform.python_version()},
        "settings": {"workers": args.workers, "seconds": args.seconds, "repeat": args.repeat,
                     "config": {k: {kk: str(vv) for kk, vv in v.items()} for k, v in SETTINGS.items()}},
        "idle": idle,
        "median_idle_core_share": med_idle,
        "idle_defaults_over_tnmjx": med_idle["defaults"] / med_idle["tnmjx"] if med_idle["tnmjx"] > 0 else None,
    }
    print(f"median idle CPU, share of one core: defaults {100 * med_idle['defaults']:.1f} %, "
          f"tnmjx {100 * med_idle['tnmjx']:.1f} %")
    if args.busy:
        walls = {k: [] for k in SETTINGS}
        for r in range(args.repeat):
            for name in (SETTINGS if r % 2 == 0 else reversed(list(SETTINGS))):
                with _cluster(name, args.workers) as cluster, Client(cluster) as client:
                    busy_pass(client, args.workers, 0.2)  # warm: imports and first tasks
                    w = busy_pass(client, args.tasks, args.task_cpu)
                walls[name].append(w)
                print(f"busy {name:8s} pass {r}: {w:.2f} s for {args.tasks} x {args.task_cpu} s of CPU")
        med = {k: statistics.median(v) for k, v in walls.items()}
        ideal = args.tasks * args.task_cpu / min(args.workers, os.cpu_count() or 1)
        result["busy"] = {"tasks": args.tasks, "task_cpu_s": args.task_cpu, "ideal_wall_s": ideal,
                          "wall_s": walls, "median_wall_s": med,
                          "defaults_over_tnmjx": med["defaults"] / med["tnmjx"]}
        print(f"busy median wall: defaults {med['defaults']:.2f} s, tnmjx {med['tnmjx']:.2f} s "
              f"(ideal {ideal:.2f} s; defaults / tnmjx = {med['defaults'] / med['tnmjx']:.3f})")
    result["load_average"] = {"before": load_before, "after": load_average()}
    write_result(args.out, result)


if __name__ == "__main__":
    main()
