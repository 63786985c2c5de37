"""Simulator throughput: amortised wall seconds per 35-s mission.

For N_k = 9, 11 and 13 (the baseline's continuous variables on each shape):

* baseline: the plain real-stiffness model (REFERENCE fidelity: real stiffness at 0.9 x the
  stability bound) on one thread, batch 1; and the same model at the fixed step the first
  prototype found stable (4e-4 s, 3e-4 s for N_k = 13);
* production fidelity on the C engine, batch 1 and batch 32 (all cores);
* production fidelity on the C engine, batch 1 on one thread (same threads as the baseline);
* MJX, batch 1 and 8, on a shortened mission (``--mjx-t-end``, default 0.5 s),
  scaled to 35 s (compile time reported separately), for ``--mjx-nk`` (default 11);
* peak resident memory of a batch of 100 production missions (shortened, ``--mem-t-end``).

Medians of ``--repeat`` runs; ratios against the baseline measured in the same run.
Writes benchmarks/results/bench_sim.json.

    python benchmarks/bench_sim.py [--quick]
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from tnmjx.design import SHAPES, baseline, combination_index, reference_scenario
from tnmjx.fileio import write_atomic
from tnmjx.model import build_shape
from tnmjx.sim import PRODUCTION, REFERENCE, Fidelity, MissionConfig, SimConfig, simulate

OUT = Path(__file__).resolve().parent / "results"
SHAPE_BY_NK = {9: SHAPES[2], 11: SHAPES[6], 13: SHAPES[11]}


def design_for(n_k: int, i: int = 0):
    shape = SHAPE_BY_NK[n_k]
    d = baseline().replace(combination=combination_index(1, 1, shape.n_k, shape.k_cls))
    # small, distinct perturbations so a batch is not one design repeated
    return d.replace(dx_1=0.01 * (i % 7), dy_2=-0.01 * (i % 5))


def per_mission(n_k, batch, fidelity, nthread=None, t_end=None, engine="mujoco", repeat=1):
    shape = SHAPE_BY_NK[n_k]
    mission = MissionConfig() if t_end is None else MissionConfig().shortened(t_end)
    if engine == "mjx":
        cfg = SimConfig.mjx(fidelity=fidelity, mission=mission)
    else:
        cfg = SimConfig(fidelity=fidelity, mission=mission, nthread=nthread)
    sm = build_shape(shape, cfg.model)
    designs = [design_for(n_k, i) for i in range(batch)]
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = simulate(sm, designs, reference_scenario(), cfg)
        times.append(time.perf_counter() - t0)
    scale = 35.0 / (mission.timeline.t_end)
    return float(np.median(times)) / batch * scale, out


def mjx_per_mission(n_k, batch, t_end):
    # the first call compiles; the second is timed
    compile_and_run, _ = per_mission(n_k, batch, PRODUCTION, t_end=t_end, engine="mjx")
    timed, out = per_mission(n_k, batch, PRODUCTION, t_end=t_end, engine="mjx")
    return timed, compile_and_run, out


def peak_memory_batch(n: int, t_end: float) -> float:
    """Peak resident set (GB) of a fresh process simulating n production missions."""
    here = str(Path(__file__).resolve().parent)
    code = (
        f"import resource, sys; sys.path.insert(0, {here!r})\n"
        "from bench_sim import per_mission\n"
        "from tnmjx.sim import PRODUCTION\n"
        f"per_mission(13, {n}, PRODUCTION, t_end={t_end!r})\n"
        "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    return int(proc.stdout.strip().splitlines()[-1]) / 1024**2


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="batch 8 instead of 32")
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--mjx-t-end", type=float, default=0.5)
    ap.add_argument("--mem-t-end", type=float, default=2.0)
    ap.add_argument("--no-mjx", action="store_true")
    ap.add_argument("--mjx-nk", type=int, nargs="*", default=[11], help="net sizes timed on MJX (compiles are slow)")
    args = ap.parse_args()
    big = 8 if args.quick else 32
    rows = {}
    for n_k in (9, 11, 13):
        r = {}
        r["baseline_reference_1thread_s"], ref = per_mission(n_k, 1, REFERENCE, nthread=1, repeat=args.repeat)
        r["baseline_timestep"] = ref.timestep
        r["production_1thread_s"], prod = per_mission(n_k, 1, PRODUCTION, nthread=1, repeat=args.repeat)
        r["production_timestep"] = prod.timestep
        r["production_batch1_s"], _ = per_mission(n_k, 1, PRODUCTION, repeat=args.repeat)
        r[f"production_batch{big}_s"], _ = per_mission(n_k, big, PRODUCTION, repeat=args.repeat)
        # the plain model as first prototyped: real stiffness at the largest step seen stable there
        plain_dt = 3e-4 if n_k == 13 else 4e-4
        r["plain_fixed_step_1thread_s"], plain = per_mission(
            n_k, 1, Fidelity(name="plain", timestep=plain_dt), nthread=1, repeat=args.repeat)
        r["plain_fixed_step"] = plain_dt
        r["plain_fixed_step_failure"] = str(plain.failure[0])
        base = r["baseline_reference_1thread_s"]
        r["speedup_1thread"] = base / r["production_1thread_s"]
        r[f"speedup_batch{big}_all_cores"] = base / r[f"production_batch{big}_s"]
        r["speedup_1thread_vs_plain_fixed_step"] = r["plain_fixed_step_1thread_s"] / r["production_1thread_s"]
        if not args.no_mjx and n_k in args.mjx_nk:
            for b in (1, 8):
                t, tc, _ = mjx_per_mission(n_k, b, args.mjx_t_end)
                r[f"mjx_batch{b}_s"] = t
                r[f"mjx_batch{b}_first_call_s"] = tc
        rows[f"N_k={n_k}"] = r
        print(f"N_k={n_k}: " + ", ".join(f"{k} {v:.4g}" if isinstance(v, float) else f"{k} {v}"
                                         for k, v in r.items()), flush=True)
    mem = peak_memory_batch(100, args.mem_t_end)
    result = {
        "machine": {"cpus": os.cpu_count(), "python": sys.version.split()[0]},
        "note": "seconds per 35-s mission, amortised over the batch; MJX timed on a shortened mission and scaled",
        "mjx_t_end": args.mjx_t_end,
        "results": rows,
        "peak_rss_gb_batch100_production": mem,
        "peak_rss_t_end": args.mem_t_end,
        "targets": {"speedup_vs_plain_real_stiffness": 4.0, "seconds_per_mission_stretch": 0.5, "peak_gb": 4.0},
    }
    name = "bench_sim_quick.json" if args.quick else "bench_sim.json"
    write_atomic(OUT / name, json.dumps(result, indent=1))
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
