"""Evaluator overhead and cache-hit throughput.

* overhead: the evaluator (keys, store look-ups, batch planning, one SQLite
  commit per batch, result assembly) over ``--n`` random designs (the whole
  space, uniform; default 200) against the bare simulator on the same
  designs and the same batches, in the same run, with the JIT compiled and
  the shape models built beforehand for both.  Passes alternate
  (bare, evaluator, bare, ...; ``--repeat`` each) and the medians are
  compared.  Target: overhead <= 5 %.
* cache hits: ``--lookups`` distinct designs (default 10,000) already in the
  store, evaluated again: designs per second including keys, the SQLite
  look-up and the objective.  Target: >= 10,000 /s.

A shortened mission (``--t-end``, default 2 s) keeps the run short.  The
evaluator's cost per design is fixed (about 5 ms on a 2-core machine, mostly
the stability bound that picks the design's batch), while the simulator's
grows with the mission: a full 35-s mission makes the overhead about 15
times smaller than the one reported here.

Writes benchmarks/results/bench_evaluate.json.

    python benchmarks/bench_evaluate.py [--n 200] [--t-end 2.0] [--repeat 2]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

import mujoco
import numpy as np

from tnmjx.design import reference_scenario
from tnmjx.evaluate import EvaluateConfig, ShapeModelCache, Store, evaluate, plan_batches, sample
from tnmjx.evaluate import keys as keys_mod
from tnmjx.evaluate.store import input_columns, outcome_records
from tnmjx.fileio import write_atomic
from tnmjx.sim import PRODUCTION, MissionConfig, SimConfig, simulate

OUT = Path(__file__).resolve().parent / "results"


def bare_pass(designs, plan, scenario, sim, cache):
    """The simulator alone on the evaluator's batches: (seconds, (N,) fuel in input order)."""
    fuel = np.empty(len(designs))
    t0 = time.perf_counter()
    for b in plan:
        out = simulate(cache.get(b.shape, sim.model), [designs[i] for i in b.items], scenario, sim)
        fuel[list(b.items)] = out.fuel
    return time.perf_counter() - t0, fuel


def evaluator_pass(designs, scenario, config, cache, folder):
    with tempfile.NamedTemporaryFile(suffix=".db", dir=folder, delete=False) as fh:
        path = fh.name
    try:
        t0 = time.perf_counter()
        res = evaluate(designs, scenario, config=config, store=path, cache=cache)
        wall = time.perf_counter() - t0
    finally:
        for suffix in ("", "-wal", "-shm"):
            if os.path.exists(path + suffix):
                os.remove(path + suffix)
    assert res.simulated == len(designs)
    return wall, res.fuel


def never(*_args, **_kw):
    raise AssertionError("a cached evaluation reached the simulator")


def cache_hits(n, scenario, config, folder, seed):
    """Designs/s of an all-cached evaluation of n distinct designs (outcomes stored beforehand)."""
    from tnmjx.sim.mission import Outcomes

    designs = sample(n, method="random", seed=seed + 1)
    settings = keys_mod.settings_json(config.sim)
    skey = keys_mod.digest(settings)
    stext = keys_mod.scenario_json(scenario)
    B = len(designs)
    fake = Outcomes(fuel=np.full(B, 0.1), cqi=np.full(B, 2.0), n_locked=np.full(B, 12), success=np.ones(B, bool),
                    failure=np.array(["none"] * B), failure_time=np.full(B, np.nan), failed_thread=np.full(B, -1),
                    peak_tension=np.ones((B, 4)), V_n=np.ones(B), S_n=np.ones(B), q_n=np.ones(B),
                    inside=np.ones(B, bool), first_contact=np.full(B, np.nan), locked=np.ones((B, 12), bool),
                    closing_tension=np.zeros((B, 12)), wall_time=0.0, timestep=1e-3, dt_bound=np.full(B, 1e-3))
    path = os.path.join(folder, "hits.db")
    with Store(path) as st:
        rows = []
        for d, rec in zip(designs, outcome_records(fake), strict=True):
            text = keys_mod.design_json(d)
            rows.append({"key": keys_mod.evaluation_key(text, stext, skey), **input_columns(d, text, stext), **rec,
                         "wall_time": 0.0})
        st.put_batch(rows, settings_key=skey, settings=settings)
        times = []
        for _ in range(3):
            t0 = time.perf_counter()
            res = evaluate(designs, scenario, config=config, store=st, simulate_fn=never)
            times.append(time.perf_counter() - t0)
        assert res.cached.all() and res.simulated == 0
    return n / min(times), min(times)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=200, help="random designs of the overhead comparison")
    ap.add_argument("--t-end", type=float, default=2.0, help="shortened mission, s")
    ap.add_argument("--repeat", type=int, default=2, help="passes of each kind (medians compared)")
    ap.add_argument("--lookups", type=int, default=10_000, help="distinct cached designs of the look-up test")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(OUT / "bench_evaluate.json"))
    args = ap.parse_args()

    scenario = reference_scenario()
    sim = SimConfig(engine="mujoco", mission=MissionConfig().shortened(args.t_end), fidelity=PRODUCTION)
    config = EvaluateConfig(sim=sim)
    designs = sample(args.n, method="random", seed=args.seed)
    cache = ShapeModelCache()

    t0 = time.perf_counter()
    plan = plan_batches(designs, scenario, config, cache)
    t_plan = time.perf_counter() - t0
    sizes = sorted({len(b.items) for b in plan})
    t0 = time.perf_counter()
    for s in sizes:  # compile the MPC for every batch size of the plan, outside the timed passes
        b = next(b for b in plan if len(b.items) == s)
        simulate(cache.get(b.shape, sim.model), [designs[i] for i in b.items], scenario, sim)
    t_warm = time.perf_counter() - t0

    bare, ev = [], []
    with tempfile.TemporaryDirectory() as folder:
        for _ in range(args.repeat):
            t, fuel_bare = bare_pass(designs, plan, scenario, sim, cache)
            bare.append(t)
            t, fuel_eval = evaluator_pass(designs, scenario, config, cache, folder)
            ev.append(t)
            print(f"bare {bare[-1]:.2f} s, evaluator {ev[-1]:.2f} s")
        identical = bool(np.array_equal(fuel_bare, fuel_eval))
        rate, t_hits = cache_hits(args.lookups, scenario, config, folder, args.seed)

    t_bare, t_eval = statistics.median(bare), statistics.median(ev)
    overhead = t_eval / t_bare - 1.0
    result = {
        "benchmark": "bench_evaluate",
        "machine": {"cpu": platform.processor() or platform.machine(), "cores": os.cpu_count(),
                    "python": platform.python_version(), "mujoco": mujoco.__version__},
        "designs": args.n, "t_end_s": args.t_end, "fidelity": sim.fidelity.name, "engine": sim.engine,
        "batches": len(plan), "batch_sizes": {str(s): sum(len(b.items) == s for b in plan) for s in sizes},
        "shapes": len({b.shape for b in plan}),
        "planning_s": t_plan, "jit_warmup_s": t_warm,
        "bare_simulator_s": bare, "evaluator_s": ev,
        "bare_median_s": t_bare, "evaluator_median_s": t_eval,
        "missions_per_s_bare": args.n / t_bare, "missions_per_s_evaluator": args.n / t_eval,
        "overhead": overhead, "overhead_target": 0.05, "overhead_ok": overhead <= 0.05,
        "outcomes_identical": identical,
        "cache_hit_lookups": args.lookups, "cache_hit_s": t_hits, "cache_hits_per_s": rate,
        "cache_hits_target_per_s": 10_000, "cache_hits_ok": rate >= 10_000,
    }
    write_atomic(args.out, json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    main()
