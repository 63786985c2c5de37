"""The MPC step's compilation with and without JAX's persistent compilation cache.

Every process that flies missions compiles the jitted MPC step
(``tnmjx.control.step_jit``) once per batch size it meets: a study's worker
meets up to ``max_batch`` sizes, and each run of a study starts new workers.
JAX can keep compiled executables on disk (``JAX_COMPILATION_CACHE_DIR``;
tnmjx leaves it off, see the README).  This script times, in fresh
processes, the first call of the step (tracing, compilation and one tick) for
each batch size in three settings:

- ``no_cache``: no persistent cache;
- ``cold``: an empty cache folder (the call compiles and writes the entry);
- ``warm``: the same folder again (the call loads the entry).

Reported: the median first-call time of each setting per batch size over
``--repeats`` rounds (the settings interleaved within a round), the saving
warm against no_cache, the cache's size on disk, and whether the step's force
is bit for bit the same in the three settings.

Usage::

    python benchmarks/bench_compile_cache.py [--sizes 1,4] [--repeats 3]
        [--out benchmarks/results/bench_compile_cache.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
from _common import load_average, write_result

ROOT = Path(__file__).resolve().parents[1]

#: the child: B random rollouts of 4 MUs, one MPC tick; prints the first call's seconds and the force's digest
CHILD = """
import sys, time
import numpy as np
from tnmjx.control import init, step_jit
from tnmjx.control.reference import minimum_energy_path
B = int(sys.argv[1])
rng = np.random.default_rng(0)
r0 = rng.normal(size=(B, 4, 3)) * 10
path = minimum_energy_path(r0, np.zeros_like(r0), r0 + 40.0, np.ones_like(r0), 25.0)
state = init(rng.uniform(2.5, 3.5, B), np.full(B, 5.0), path)
x = np.concatenate([r0, np.zeros_like(r0)], axis=-1)
t0 = time.perf_counter()
force, state = step_jit(x, 0.0, state)
dt = time.perf_counter() - t0
import hashlib
print(dt, hashlib.sha256(np.asarray(force).tobytes()).hexdigest())
"""


def first_call(batch: int, cache: Path | None) -> tuple[float, str]:
    """Seconds of the step's first call in a fresh process, with ``cache`` as the persistent cache (or none),
    and the SHA-256 of the force it returned."""
    env = {k: v for k, v in os.environ.items() if not k.startswith("JAX_COMPILATION_CACHE")}
    if cache is not None:
        env["JAX_COMPILATION_CACHE_DIR"] = str(cache)
    out = subprocess.run([sys.executable, "-c", CHILD, str(batch)], env=env, cwd=ROOT, capture_output=True,
                         text=True, check=True)
    seconds, digest = out.stdout.strip().splitlines()[-1].split()
    return float(seconds), digest


def run(sizes: list[int], repeats: int = 3) -> dict:
    times: dict[int, dict[str, list[float]]] = {b: {"no_cache": [], "cold": [], "warm": []} for b in sizes}
    size_bytes = 0
    same = True  # the force is bit for bit the same in every setting
    for _ in range(repeats):
        for b in sizes:
            folder = Path(tempfile.mkdtemp(prefix="tnmjx-jax-cache-"))
            try:
                digests = set()
                for setting in ("no_cache", "cold", "warm"):
                    seconds, digest = first_call(b, None if setting == "no_cache" else folder)
                    times[b][setting].append(seconds)
                    digests.add(digest)
                same &= len(digests) == 1
                size_bytes = max(size_bytes, sum(p.stat().st_size for p in folder.rglob("*") if p.is_file()))
            finally:
                shutil.rmtree(folder, ignore_errors=True)
    per_size = {}
    for b in sizes:
        med = {k: float(np.median(v)) for k, v in times[b].items()}
        per_size[str(b)] = {"median_s": med, "all_s": times[b],
                            "saving_s": med["no_cache"] - med["warm"],
                            "warm_over_no_cache": med["warm"] / med["no_cache"]}
        print(f"batch {b}: first call {med['no_cache']:.2f} s without a cache, {med['cold']:.2f} s filling it, "
              f"{med['warm']:.2f} s from it ({med['warm'] / med['no_cache']:.2f}x)")
    print(f"cache entry on disk: {size_bytes / 1024:.0f} KiB; the force is bit for bit the same in every "
          f"setting: {same}")
    import jax

    return {"sizes": per_size, "repeats": repeats, "entry_bytes": size_bytes, "same_force_bits": same,
            "jax": jax.__version__,
            "machine": {"cpus": os.cpu_count(), "platform": platform.platform(), "load_average": load_average()}}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--sizes", default="1,4", help="batch sizes (comma-separated)")
    p.add_argument("--repeats", type=int, default=3)
    p.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_compile_cache.json"))
    args = p.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",")]
    write_result(args.out, run(sizes, args.repeats))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
