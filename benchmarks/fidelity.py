"""Fidelity contract: production settings against the reference on a validation set.

Reference fidelity: real thread stiffness E pi r^2 / L0 at the stability-bound
time step (tnmjx.sim.REFERENCE); its convergence is checked by halving the
step on a subset.  Candidate production settings are compared with it on
>= 50 designs spread over the design space (all three N_k, all five
thrusters, the baseline included): success label, fuel (within 2 %), I_CQI
(within 10 % or 0.1 absolute), and the tension-failure label.

One candidate is the reference itself with the debris started 1 micrometre
off (``reference, debris +1 um``): no modelling choice can agree with the
reference better than the reference agrees with itself under a perturbation
far below any physical uncertainty, so its row is the noise floor of each
criterion (the capture's final shape is sensitive to its initial state).

Writes benchmarks/results/fidelity.json and a Markdown table
benchmarks/results/fidelity.md.

    python benchmarks/fidelity.py [--n 50] [--halve 8]
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import time
from pathlib import Path

import numpy as np
from scipy.stats import qmc

from tnmjx.design import LOWER, SHAPES, UPPER, Design, baseline, combination_index, reference_scenario
from tnmjx.fileio import write_atomic
from tnmjx.model import build_shape
from tnmjx.sim import Fidelity, SimConfig, simulate

OUT = Path(__file__).resolve().parent / "results"
#: The reference scenario with the debris moved 1 micrometre along x (the noise-floor candidate).
_REFERENCE = reference_scenario()
NUDGED = dataclasses.replace(_REFERENCE, r_D=tuple(np.add(_REFERENCE.r_D, (1e-6, 0.0, 0.0))))
#: label -> (fidelity, scenario); scenario None is the reference scenario.
CANDIDATES = {
    "k/10, stable dt": (Fidelity(name="k10_stable", stiffness_scale=0.1), None),
    "k/10, dt 1e-3": (Fidelity(name="k10_dt1e-3", stiffness_scale=0.1, timestep=1e-3), None),
    "k/4, stable dt": (Fidelity(name="k4_stable", stiffness_scale=0.25), None),
    "reference, debris +1 um": (Fidelity(name="reference"), NUDGED),
}


def validation_set(n: int, seed: int = 0) -> list[Design]:
    """The baseline plus n - 1 Sobol designs; combinations cycle through thrusters, materials and shapes."""
    x = qmc.scale(qmc.Sobol(17, seed=seed).random(n - 1), LOWER, UPPER)
    designs = [baseline()]
    for i, xi in enumerate(x):
        shape = SHAPES[(i * 5) % len(SHAPES)]
        idx = combination_index(i % 5 + 1, (i // 5) % 3 + 1, shape.n_k, shape.k_cls)
        designs.append(Design(tuple(xi), idx))
    return designs


def run(designs, fidelity, batch=8, scenario=None):
    rows = [None] * len(designs)
    by_shape = {}
    for i, d in enumerate(designs):
        by_shape.setdefault(d.shape, []).append(i)
    for shape, ids in by_shape.items():
        sm = build_shape(shape)
        for k in range(0, len(ids), batch):
            chunk = ids[k : k + batch]
            t0 = time.perf_counter()
            out = simulate(sm, [designs[i] for i in chunk], scenario or reference_scenario(),
                           SimConfig(fidelity=fidelity))
            wall = (time.perf_counter() - t0) / len(chunk)
            for j, i in enumerate(chunk):
                rows[i] = {**out.row(j), "wall_per_mission": wall, "timestep": out.timestep}
            print(f"  {fidelity.name} {shape.name}: {len(chunk)} missions, {wall:.2f} s/mission", flush=True)
    return rows


def compare(ref, prod):
    agree = ref["success"] == prod["success"]
    fuel_ok = abs(prod["fuel"] - ref["fuel"]) <= 0.02 * ref["fuel"]
    cqi_ok = abs(prod["cqi"] - ref["cqi"]) <= max(0.1, 0.1 * abs(ref["cqi"]))
    tension_ok = (ref["failure"] == "tension") == (prod["failure"] == "tension")
    return {"label": agree, "fuel": fuel_ok, "cqi": cqi_ok, "tension": tension_ok}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=50)
    ap.add_argument("--halve", type=int, default=8, help="designs re-run at half the reference step")
    ap.add_argument("--reuse-reference", action="store_true",
                    help="take the reference runs from a stored fidelity.json of the same validation set")
    args = ap.parse_args()
    designs = validation_set(args.n)
    print(f"validation set: {len(designs)} designs")
    previous = OUT / "fidelity.json"
    old = json.loads(previous.read_text()) if previous.exists() and args.reuse_reference else None
    if old is not None and old["designs"] == [d.to_dict() for d in designs]:
        print("reusing the stored reference runs of", previous)
        ref = old["reference"]
    else:
        old = None
        ref = run(designs, Fidelity(name="reference"))
    result = {"designs": [d.to_dict() for d in designs], "reference": ref, "candidates": {}}
    if old is not None:
        # keep the stored candidates that this run does not redo
        result["candidates"] = {k: v for k, v in old.get("candidates", {}).items() if k not in CANDIDATES}
    old_candidates = dict((old or {}).get("candidates", {}))
    half = []
    if old is not None and "reference_half_dt" in old:
        result["reference_half_dt"] = old["reference_half_dt"]
        half = old["reference_half_dt"]["comparison"]
    elif args.halve:
        sub = designs[: args.halve]
        half_rows = []
        for d, r in zip(sub, ref, strict=False):
            fid = Fidelity(name="reference_half_dt", timestep=r["timestep"] / 2)
            half_rows.extend(run([d], fid))
        for r, h in zip(ref, half_rows, strict=False):
            half.append({"fuel_rel": (h["fuel"] - r["fuel"]) / r["fuel"], "label_same": h["success"] == r["success"],
                         "cqi_abs": h["cqi"] - r["cqi"], "failure_same": h["failure"] == r["failure"]})
        result["reference_half_dt"] = {"rows": half_rows, "comparison": half}
    for label, (fid, scenario) in CANDIDATES.items():
        stored = old_candidates.get(label)
        scen = None if scenario is None else scenario.to_dict()
        if stored is not None and stored["fidelity"] == fid.to_dict() and stored.get("scenario") == scen:
            print("reusing the stored runs of", label)
            rows = stored["rows"]
        else:
            rows = run(designs, fid, scenario=scenario)
        cmp = [compare(r, p) for r, p in zip(ref, rows, strict=True)]
        valid = [c for c, r in zip(cmp, ref, strict=True) if r["failure"] == "none"]
        summary = {
            "label_agreement": float(np.mean([c["label"] for c in cmp])),
            "tension_label_agreement": float(np.mean([c["tension"] for c in cmp])),
            "fuel_within_2pct": float(np.mean([c["fuel"] for c in valid])) if valid else None,
            "cqi_within_tol": float(np.mean([c["cqi"] for c in valid])) if valid else None,
            "median_wall_per_mission": float(np.median([r["wall_per_mission"] for r in rows])),
            "median_wall_per_mission_reference": float(np.median([r["wall_per_mission"] for r in ref])),
        }
        result["candidates"][label] = {"fidelity": fid.to_dict(), "scenario": scen, "rows": rows, "comparison": cmp,
                                       "summary": summary}
        print(label, json.dumps(summary, indent=1))
        write(result, designs, half)


def write(result, designs, half):
    """Write the JSON and the Markdown table (after every candidate, so a long run keeps its results)."""
    write_atomic(OUT / "fidelity.json", json.dumps(result, indent=1, default=str))
    lines = ["# Fidelity contract", "", f"{len(designs)} designs; reference: real stiffness, stable step.", ""]
    if half:
        lines += ["Reference convergence (half step, first designs): max |fuel change| "
                  f"{max(abs(h['fuel_rel']) for h in half):.2%}, labels unchanged: "
                  f"{sum(h['label_same'] for h in half)}/{len(half)}", ""]
    if any(c.get("scenario") is not None for c in result["candidates"].values()):
        lines += ["The row `reference, debris +1 um` is the reference against itself with the debris started "
                  "1 micrometre off: the noise floor of each criterion. A criterion that the reference meets on "
                  "fewer designs than the contract asks for cannot be met by any setting.", ""]
    lines += ["| candidate | success label | tension label | fuel within 2 % | I_CQI within tol | s/mission | "
              "ref s/mission |", "|---|---|---|---|---|---|---|"]
    for label, c in result["candidates"].items():
        s = c["summary"]
        lines.append(f"| {label} | {s['label_agreement']:.0%} | {s['tension_label_agreement']:.0%} | "
                     f"{s['fuel_within_2pct']:.0%} | {s['cqi_within_tol']:.0%} | {s['median_wall_per_mission']:.2f} | "
                     f"{s['median_wall_per_mission_reference']:.2f} |")
    lines += ["", "| # | shape | ref success | ref fuel | ref CQI | ref failure | " + " | ".join(
        f"{k} success / fuel / CQI / failure" for k in result["candidates"]) + " |",
        "|---|---|---|---|---|---|" + "---|" * len(result["candidates"])]
    for i, (d, r) in enumerate(zip(designs, result["reference"], strict=True)):
        cells = []
        for c in result["candidates"].values():
            p = c["rows"][i]
            cells.append(f"{p['success']} / {p['fuel']:.4f} / {p['cqi']:.2f} / {p['failure']}")
        lines.append(f"| {i} | {d.shape.name} | {r['success']} | {r['fuel']:.4f} | {r['cqi']:.2f} | {r['failure']} | "
                     + " | ".join(cells) + " |")
    write_atomic(OUT / "fidelity.md", "\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
