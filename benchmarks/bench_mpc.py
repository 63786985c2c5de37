"""One MPC control tick for a batch of rollouts: the JAX solver against a loop over osqp.

Setup: ``--rollouts`` random designs of the design space (SPEC section 6)
flying their reference missions (SPEC section 4) as ideal double
integrators (no net), 4 MUs each.  The controller first flies ``--warmup``
ticks (which also compiles the jitted step); then, for ``--ticks`` ticks,
the same measured states are given to

- the JAX step: ``jax.jit(tnmjx.control.step)`` on all rollouts x 4 MUs at
  once, float64, warm-started from the previous tick's plan;
- the osqp loop: the study's serial approach, one osqp problem per
  (rollout, MU), set up once and re-solved per tick with the new reference
  and measured state (osqp warm-starts itself), for two settings: osqp's
  defaults (eps 1e-3, no polishing) and the reference settings of the tests
  (eps 1e-9, polishing).

Reported: the median tick time of each, the speed-up of JAX against each
osqp loop, the largest |u_jax - u_osqp_reference| over the timed ticks, and
the solver's iteration counts; float32 JAX timing as an extra, and a
stress tick (cold start, states 10 m off the reference, mostly saturated).  The host is
shared, so the numbers come from one run of all variants on the same
states, interleaved tick by tick.

Usage::

    python benchmarks/bench_mpc.py [--rollouts 100] [--ticks 20] [--warmup 20]
        [--seed 0] [--out benchmarks/results/bench_mpc.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import jax
import numpy as np

from tnmjx.fileio import write_atomic

ROOT = Path(__file__).resolve().parents[1]


def _designs(n: int, seed: int):
    from tnmjx.design import LOWER, N_COMBINATIONS, UPPER, Design

    rng = np.random.default_rng(seed)
    x = LOWER + rng.random((n, LOWER.size)) * (UPPER - LOWER)
    combos = rng.integers(1, N_COMBINATIONS + 1, n)
    return [Design(tuple(xi), int(c)) for xi, c in zip(x, combos, strict=True)]


def run(rollouts: int = 100, ticks: int = 20, warmup: int = 20, seed: int = 0) -> dict:
    """Time the JAX tick and the osqp loops; returns the result record."""
    import jax.numpy as jnp
    import osqp

    from tnmjx import control
    from tnmjx.control import osqp_ref
    from tnmjx.design import Timeline, reference_scenario

    timeline = Timeline()
    targets = control.mission_targets(_designs(rollouts, seed), reference_scenario(), timeline)
    path = control.minimum_energy_path(targets.r_0, targets.v_0, targets.r_final, targets.v_final, timeline.t_f)
    config = control.MPCConfig(dt=timeline.dt_control)
    dt = config.dt

    def make_state(dtype):
        p = control.ReferencePath(*(jnp.asarray(a, dtype) for a in path))
        return control.init(jnp.asarray(targets.mass, dtype), jnp.asarray(targets.F_max, dtype), p, config)

    A, B = control.zoh_double_integrator(targets.mass, dt)
    step = jax.jit(control.step)
    x = np.concatenate([targets.r_0, targets.v_0], axis=-1)

    banks = {
        name: [
            [osqp_ref.OsqpMPC(A[b], B[b], targets.F_max[b] / np.sqrt(3), config, settings) for _ in range(4)]
            for b in range(rollouts)
        ]
        for name, settings in (
            ("osqp_default", dict(eps_abs=1e-3, eps_rel=1e-3, polishing=False)),
            ("osqp_reference", None),
        )
    }

    def osqp_tick(bank, x, t):
        xr = np.asarray(control.horizon_reference(path, t, config))
        t0 = time.perf_counter()
        plans = np.stack([np.stack([bank[b][i].solve(x[b, i], xr[b, i]) for i in range(4)]) for b in range(rollouts)])
        return time.perf_counter() - t0, plans

    def advance(x, force):
        return np.einsum("bij,bmj->bmi", A, x) + np.einsum("bij,bmj->bmi", B, force)

    with jax.enable_x64(True):
        # Warm-up: fly the mission, compile, and let osqp's warm starts settle.
        state = make_state(jnp.float64)
        history = []
        for k in range(warmup):
            history.append(x)
            force, state = step(jnp.asarray(x), k * dt, state)
            force = np.asarray(force)
            for bank in banks.values():
                osqp_tick(bank, x, k * dt)
            x = advance(x, force)
        times = {"jax_float64": [], "osqp_default": [], "osqp_reference": []}
        max_diff, iters = 0.0, []
        for k in range(warmup, warmup + ticks):
            history.append(x)
            t = k * dt
            xj = jnp.asarray(x)
            jax.block_until_ready(xj)
            t0 = time.perf_counter()
            force, state = step(xj, t, state)
            jax.block_until_ready(force)
            times["jax_float64"].append(time.perf_counter() - t0)
            iters.append(np.asarray(state.iterations))
            for name, bank in banks.items():
                elapsed, plans = osqp_tick(bank, x, t)
                times[name].append(elapsed)
                if name == "osqp_reference":
                    jax_plans = np.moveaxis(np.asarray(state.plan).reshape(rollouts, config.horizon, 4, 3), 2, 1)
                    max_diff = max(max_diff, float(np.abs(jax_plans - plans).max() / targets.F_max.min()))
            x = advance(x, np.asarray(force))
        x_end, t_end = x, (warmup + ticks) * dt

        # Stress: cold start (zero plan) from states 10 m / 2 m/s off the reference, mostly saturated.
        rng = np.random.default_rng(seed + 1)
        t_s = 5.0
        r, v, _ = control.reference_state(path, t_s)
        x_s = jnp.asarray(np.concatenate([r, v], axis=-1) + rng.normal(size=x.shape) * [10, 10, 10, 2, 2, 2])
        cold = make_state(jnp.float64)
        f_s, s_s = step(x_s, t_s, cold)
        jax.block_until_ready(f_s)
        stress = []
        for _ in range(ticks):
            t0 = time.perf_counter()
            f_s, s_s = step(x_s, t_s, cold)
            jax.block_until_ready(f_s)
            stress.append(time.perf_counter() - t0)
        u_max = targets.F_max / np.sqrt(3)
        stress_record = {
            "median_ms": float(np.median(stress) * 1e3),
            "loop_iterations": int(np.asarray(s_s.iterations).max()),
            "fraction_first_inputs_saturated": float(
                np.mean(np.abs(np.asarray(f_s)) == u_max[:, None, None])
            ),
            "all_converged": bool(np.all(np.asarray(s_s.residual) <= 1e-9 * u_max[:, None, None])),
        }

    # float32: the same measured states replayed (timing only).
    with jax.enable_x64(False):
        state32 = make_state(jnp.float32)
        t32, iters32 = [], []
        for k in range(warmup + ticks):
            x32 = jnp.asarray(history[k], jnp.float32)
            jax.block_until_ready(x32)
            t0 = time.perf_counter()
            f32, state32 = step(x32, jnp.float32(k * dt), state32)
            jax.block_until_ready(f32)
            if k >= warmup:
                t32.append(time.perf_counter() - t0)
                iters32.append(int(np.asarray(state32.iterations).max()))
        times["jax_float32"] = t32

    med = {k: float(np.median(v) * 1e3) for k, v in times.items()}
    iters = np.stack(iters)
    return {
        "benchmark": "one MPC control tick, rollouts x 4 MUs",
        "rollouts": rollouts,
        "mus": 4,
        "qps_per_tick": rollouts * 4,
        "timed_ticks": ticks,
        "warmup_ticks": warmup,
        "seed": seed,
        "t_start_s": warmup * dt,
        "median_ms": med,
        "speedup_jax64_vs_osqp_default": med["osqp_default"] / med["jax_float64"],
        "speedup_jax64_vs_osqp_reference": med["osqp_reference"] / med["jax_float64"],
        "targets": {"jax_tick_ms_max": 5.0, "speedup_min": 20.0},
        "meets_targets": bool(med["jax_float64"] <= 5.0 and med["osqp_default"] / med["jax_float64"] >= 20.0),
        "max_abs_u_jax_minus_osqp_reference_over_F_max": max_diff,
        "stress_cold_saturated_tick_jax_float64": stress_record,
        "solver_iterations_per_qp": {
            "max": int(iters.max()),
            "mean": float(iters.mean()),
            "loop_iterations_per_tick_median": float(np.median(iters.max(axis=(1, 2, 3)))),
            "float32_loop_iterations_per_tick_max": max(iters32),
        },
        "all_ticks_ms": {k: [round(v * 1e3, 4) for v in vals] for k, vals in times.items()},
        "final_state_finite": bool(np.all(np.isfinite(x_end))),
        "t_end_s": t_end,
        "host": {
            "platform": platform.platform(),
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "jax": jax.__version__,
            "jax_backend": jax.default_backend(),
            "osqp": osqp.__version__,
            "load_average_1min": os.getloadavg()[0],
        },
    }


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rollouts", type=int, default=100)
    parser.add_argument("--ticks", type=int, default=20)
    parser.add_argument("--warmup", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_mpc.json"))
    args = parser.parse_args(argv)
    result = run(args.rollouts, args.ticks, args.warmup, args.seed)
    write_atomic(args.out, json.dumps(result, indent=2) + "\n")
    m = result["median_ms"]
    print(
        f"JAX f64 {m['jax_float64']:.2f} ms, f32 {m['jax_float32']:.2f} ms; osqp default {m['osqp_default']:.1f} ms "
        f"(x{result['speedup_jax64_vs_osqp_default']:.1f}), reference {m['osqp_reference']:.1f} ms "
        f"(x{result['speedup_jax64_vs_osqp_reference']:.1f}); max |du|/F_max "
        f"{result['max_abs_u_jax_minus_osqp_reference_over_F_max']:.2e}"
    )


if __name__ == "__main__":
    main()
