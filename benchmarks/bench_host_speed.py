"""Is this host as fast as the one the simulator benchmark ran on?

Long runs (the paper-scale survey) are planned from missions a minute, and
those depend on the host as much as on tnmjx.  This times the one figure of
``bench_sim.py`` that needs nothing but a single core: the baseline design
on N_k = 9 at REFERENCE fidelity, one thread, batch 1, the full 35 s
mission (``baseline_reference_1thread_s``), measured the same way (the
first call in a fresh process, JAX's MPC compilation included), then again
warm, and gives the ratio to the figure in ``results/bench_sim.json``.

It also reads the CPU time the hypervisor gave to others while the timing
ran (the ``steal`` column of /proc/stat), which a virtual machine's
``top`` shows as ``st``: a host busy elsewhere is slower without any other
sign.  Run it on a quiet machine (it refuses to time beside a load average
above ``--max-load`` unless told otherwise).

    python benchmarks/bench_host_speed.py [--repeat 3]

Writes benchmarks/results/bench_host_speed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import time
from pathlib import Path

from _common import load_average, write_result
from bench_sim import OUT, per_mission

from tnmjx.sim import REFERENCE

KEY = "baseline_reference_1thread_s"


def cpu_ticks() -> dict[str, int] | None:
    """The machine's CPU time so far by kind, in clock ticks (None where /proc/stat is unreadable)."""
    try:
        fields = Path("/proc/stat").read_text().splitlines()[0].split()
    except (OSError, IndexError):
        return None
    names = ("user", "nice", "system", "idle", "iowait", "irq", "softirq", "steal")
    return dict(zip(names, (int(v) for v in fields[1:1 + len(names)]), strict=False))


def steal_share(before: dict[str, int] | None, after: dict[str, int] | None) -> float | None:
    """The share of all CPU time between two readings that the hypervisor gave to others."""
    if before is None or after is None:
        return None
    total = sum(after.values()) - sum(before.values())
    return (after["steal"] - before["steal"]) / total if total > 0 else None


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeat", type=int, default=3, help="warm timings after the first call (median reported)")
    ap.add_argument("--max-load", type=float, default=0.5,
                    help="refuse to time above this 1-minute load average (the machine is busy)")
    ap.add_argument("--force", action="store_true", help="time even on a busy machine (the figures say so)")
    args = ap.parse_args()
    if args.repeat < 1:
        ap.error(f"--repeat: {args.repeat} must be at least 1")
    load = load_average()
    if load is not None and load > args.max_load and not args.force:
        print(f"load average {load:.2f} > --max-load {args.max_load}: the timing would measure the other work; "
              "run it on a quiet machine or pass --force", file=sys.stderr)
        return 2
    ref_path = OUT / "bench_sim.json"
    recorded = json.loads(ref_path.read_text())["results"]["N_k=9"][KEY] if ref_path.is_file() else None

    t_before, wall0 = cpu_ticks(), time.perf_counter()
    first, _ = per_mission(9, 1, REFERENCE, nthread=1)
    warm = [per_mission(9, 1, REFERENCE, nthread=1)[0] for _ in range(args.repeat)]
    t_after, wall = cpu_ticks(), time.perf_counter() - wall0
    steal = steal_share(t_before, t_after)

    result = {
        "machine": {"cpus": os.cpu_count(), "cpu_model": cpu_model(), "python": sys.version.split()[0]},
        "note": (f"seconds per 35-s mission: {KEY} of bench_sim.py (baseline design, N_k = 9, REFERENCE, "
                 "one thread, batch 1); first call in a fresh process as bench_sim times it, then warm"),
        "first_call_s": first,
        "warm_s": warm,
        "warm_median_s": statistics.median(warm),
        "recorded_s": recorded,
        "recorded_in": str(ref_path.relative_to(OUT.parent.parent)) if recorded is not None else None,
        "ratio_first_call_to_recorded": first / recorded if recorded else None,
        "steal_share": steal,
        "wall_s": wall,
        "load_average_1min": {"before": load, "after": load_average()},
        "max_load": args.max_load,
        "forced_on_busy_machine": bool(args.force and load is not None and load > args.max_load),
    }
    write_result(OUT / "bench_host_speed.json", result)
    ratio = result["ratio_first_call_to_recorded"]
    print(f"first call {first:.1f} s, warm median {result['warm_median_s']:.1f} s"
          + (f"; recorded {recorded:.1f} s, ratio {ratio:.2f}" if ratio else "")
          + (f"; steal {steal:.1%} of CPU time" if steal is not None else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
