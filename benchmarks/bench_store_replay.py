"""Is this host as fast as it was when an evaluation store's missions were simulated?

A long study's simulation time a mission (the cost sidecars, results.json
``sim_s``) mixes the designs' cost with the host's speed.  This separates
the two: it simulates stored missions again, one at a time on one thread
(C engine, reference fidelity, the stored scenario), checks that fuel
and step come out as stored (the same settings), and gives the ratio of the
time now to the wall time the store kept for each.  Pick missions from two
stretches of the store's rows (``--early``/``--late``, rowid ranges) to see
whether a rise comes from the host (both ratios up) or from the designs
(a smaller step, more steps).  Run it on a quiet machine.

    python benchmarks/bench_store_replay.py --store studies/results/state/paper/store.db \
        --early 4400:5400 --late 6760:7000 [--n 2] [--n-k 9]

Writes benchmarks/results/bench_store_replay.json.
"""

from __future__ import annotations

import argparse
import json
import sqlite3
import statistics
import time
from pathlib import Path

from _common import load_average, write_result

from tnmjx.design import Design, Scenario
from tnmjx.model import build_shape
from tnmjx.sim import REFERENCE, SimConfig, simulate

OUT = Path(__file__).parent / "results" / "bench_store_replay.json"


def _span(text: str) -> tuple[int, int]:
    """``LO:HI`` as two rowids, LO <= HI; argparse names the option of a malformed one."""
    lo, sep, hi = text.partition(":")
    try:
        span = int(lo), int(hi)
    except ValueError:
        span = None
    if not sep or span is None or span[0] > span[1]:
        raise argparse.ArgumentTypeError(f"{text!r} is not a rowid range LO:HI with integers LO <= HI")
    return span


def _rows(db: sqlite3.Connection, span: tuple[int, int], n: int, n_k: int) -> list[tuple]:
    lo, hi = span
    return db.execute(
        "SELECT rowid, design, scenario, wall_time, timestep, fuel FROM evaluations WHERE N_k = ? AND success = 1 "
        "AND rowid BETWEEN ? AND ? ORDER BY rowid LIMIT ?",
        (n_k, lo, hi, n)).fetchall()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--store", required=True, help="the evaluation store (SQLite); read only")
    ap.add_argument("--early", type=_span, default="4400:5400", help="rowid range LO:HI of the first stretch")
    ap.add_argument("--late", type=_span, default="6760:7000", help="rowid range LO:HI of the second stretch")
    ap.add_argument("--n", type=int, default=2, help="missions from each stretch")
    ap.add_argument("--n-k", type=int, default=9, help="net shape's N_k of the missions picked")
    ap.add_argument("--out", type=Path, default=OUT)
    args = ap.parse_args()
    db = sqlite3.connect(f"file:{args.store}?mode=ro", uri=True)
    config = SimConfig(engine="mujoco", fidelity=REFERENCE, nthread=1)
    load = load_average()
    result = {"store": str(args.store), "n_k": args.n_k, "load_average_before": load, "stretches": {}}
    for tag, span in (("early", args.early), ("late", args.late)):
        rows = _rows(db, span, args.n, args.n_k)
        if not rows:
            raise SystemExit(f"--{tag} {span[0]}:{span[1]}: no successful N_k {args.n_k} mission")
        missions = []
        for rowid, design, scenario, stored_wall, stored_dt, stored_fuel in rows:
            d = Design.from_dict(json.loads(design))
            sm = build_shape(d.shape)
            t0 = time.perf_counter()
            o = simulate(sm, [d], Scenario.from_dict(json.loads(scenario)), config)
            wall = time.perf_counter() - t0
            m = {"rowid": rowid, "stored_wall_s": stored_wall, "now_wall_s": wall, "ratio": wall / stored_wall,
                 "timestep": float(o.timestep), "same_fuel_and_step": bool(
                     float(o.fuel[0]) == stored_fuel and float(o.timestep) == stored_dt)}
            print(f"{tag} row {rowid}: stored {stored_wall:.1f} s, now {wall:.1f} s (x{m['ratio']:.2f}), "
                  f"step {m['timestep']:.3g} s, same fuel and step: {m['same_fuel_and_step']}", flush=True)
            missions.append(m)
        result["stretches"][tag] = {"span": f"{span[0]}:{span[1]}", "missions": missions,
                                    "median_ratio": statistics.median(m["ratio"] for m in missions)}
    write_result(args.out, result)


if __name__ == "__main__":
    main()
