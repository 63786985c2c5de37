"""SQP refinement: SLSQP on the continuous variables of both optima, combination frozen (SPEC section 9).

Gradients are forward differences (one batched evaluator call of 17
perturbed designs per gradient).  A simulated capture is rough at small
scales: at the paper's fidelity a change of an optimum in its last digits
moves its fuel by about 1e-5 kg, as much as a change of 1e-3 of a variable's
range does, so a forward difference at such a step measures the roughness,
not the slope.  Each refinement therefore starts with a noise scan
(:func:`tnmjx.optimize.noise_scan`): the objective along random directions at
a ladder of steps, which gives the noise floor, how far the optimum lies below
its neighbours (an optimum picked among thousands of rough evaluations lies
low), and the smallest step whose change stands ten noise floors clear
**[choice]**, the step of the differences (unless the scale fixes one).
Reports whether each optimum improved, by how much, and by how many noise
floors.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from studies.common import (
    Budget,
    Report,
    Workspace,
    finish,
    fmt,
    main_for,
    pyplot,
    read_json,
    require_complete,
    save_figure,
    scale_note,
    write_unreported,
)
from tnmjx.errors import BudgetExhausted

NAME = "refine"


def run(ws: Workspace, budget: Budget | None = None) -> dict:
    from studies.compare import LABELS, RUNS
    from tnmjx.design import Design, variables
    from tnmjx.optimize import refine_design, scan_design

    budget = Budget() if budget is None else budget
    started = time.monotonic()
    cmp_res = require_complete(ws, "compare")
    sc = ws.scale
    beta, beta_source = ws.beta()
    path = ws.study_dir(NAME) / "results.json"
    old = read_json(path).get("runs", {}) if path.is_file() else {}
    # a refinement is kept only for the optimum it started from (the comparison may have been run again)
    # and where it has a noise scan of this scale's settings (one from before the scan is done again)
    runs = {k: v for k, v in old.items()
            if v.get("done") and _scanned_as(v.get("scan"), sc) and k in cmp_res["runs"]
            and v.get("design0") == cmp_res["runs"][k]["best_design"]}
    ev = ws.evaluator(budget, beta=beta)
    try:
        for name in RUNS:
            if name in runs or budget():
                continue
            d0 = Design.from_dict(cmp_res["runs"][name]["best_design"])
            try:
                scan = scan_design(ev, d0, steps=sc.sqp_scan_steps, n_dirs=sc.sqp_scan_dirs,
                                   small=sc.sqp_scan_small, snr=sc.sqp_scan_snr, seed=sc.seed)
                step = scan.step if sc.sqp_step is None else sc.sqp_step
                rr = refine_design(ev, d0, step=step, maxiter=sc.sqp_maxiter)
            except BudgetExhausted:
                break
            r = rr.result
            ev([rr.design])
            o = ev.last
            runs[name] = {
                "label": LABELS[name], "f0": r.f0, "f": r.f, "v0": r.v0, "v": r.v, "improved": r.improved,
                "n_evals": r.n_evals, "nit": r.nit, "message": r.message, "design0": d0.to_dict(),
                "scan": scan.to_dict(), "step": step,
                "gain_in_noise": (r.f0 - r.f) / scan.sigma if scan.sigma > 0 else None,
                "design": rr.design.to_dict(),
                "change": {v.name: float(b - a) for v, a, b in
                           zip(variables.CONTINUOUS, d0.vector, rr.design.vector, strict=True)},
                "outcome": {"fuel": float(o.fuel[0]), "cqi": float(o.cqi[0]), "n_locked": int(o.n_locked[0]),
                            "success": bool(o.success[0])},
                "done": True,
            }
            write_unreported(ws, NAME, _result(ws, runs, beta, beta_source), started)
    finally:
        ev.close()
    return finish(ws, sys.modules[__name__], _result(ws, runs, beta, beta_source), started)


def _scanned_as(scan: dict | None, sc) -> bool:
    """Whether a stored noise scan ``scan`` (``NoiseScan.to_dict``) was taken with the scale ``sc``'s
    ladder, directions, ``small`` and ``snr`` (a refinement without one, or with another, is done again)."""
    if not isinstance(scan, dict):
        return False
    return (scan.get("steps") == sorted(sc.sqp_scan_steps) and len(scan.get("f") or ()) == sc.sqp_scan_dirs
            and scan.get("small") == sc.sqp_scan_small and scan.get("snr") == sc.sqp_scan_snr)


def _result(ws: Workspace, runs: dict, beta: float, beta_source: str) -> dict:
    from studies.compare import RUNS

    return {"name": NAME, "scale": ws.scale.name, "complete": len(runs) == len(RUNS),
            "progress": f"{len(runs)} of {len(RUNS)} optima refined", "runs": runs, "beta": beta,
            "beta_source": beta_source}


def plot(ws: Workspace) -> list[Path]:
    """The change of each continuous variable (normalised by its range), per optimum."""
    plt = pyplot()

    from tnmjx.design import variables

    res = read_json(ws.study_dir(NAME) / "results.json")
    runs = res.get("runs", {})
    if not runs:
        return []
    names = [v.name for v in variables.CONTINUOUS]
    span = np.asarray(variables.UPPER) - np.asarray(variables.LOWER)
    fig, ax = plt.subplots(figsize=(10, 3.4))
    w = 0.8 / len(runs)
    for k, r in enumerate(runs.values()):
        dx = np.array([r["change"][n] for n in names]) / span
        ax.bar(np.arange(len(names)) + k * w, dx, width=w, label=f"{r['label']} (improved: {fmt(r['improved'])})")
    ax.set_xticks(np.arange(len(names)) + w * (len(runs) - 1) / 2, names, rotation=60, fontsize=8)
    ax.set_ylabel("change / variable range")
    ax.axhline(0, color="k", lw=0.5)
    ax.legend(fontsize=8)
    fig.suptitle("SQP refinement: change of the continuous variables")
    out = [save_figure(fig, ws.study_dir(NAME) / "refinement.png")]
    scanned = [r for r in runs.values() if "scan" in r]
    if scanned:
        out.append(_plot_scan(plt, scanned, ws.study_dir(NAME) / "noise_scan.png"))
    return out


def _plot_scan(plt, runs: list[dict], path: Path) -> Path:
    """Per optimum, abs(f - the small steps' mean) against the step along each direction (points), their
    median (line), the noise floor and ten of it (dashed) and the chosen step (dotted); log-log."""
    fig, axes = plt.subplots(1, len(runs), figsize=(5.2 * len(runs), 3.8), squeeze=False)
    for ax, r in zip(axes[0], runs, strict=True):
        sc = r["scan"]
        h, f = np.asarray(sc["steps"]), np.asarray(sc["f"])
        small = h <= sc["small"]
        mean = f[:, small].mean()
        floor = max(sc["sigma"], 1e-300)
        dev = np.maximum(np.abs(f - mean), floor / 100)  # a zero change drawn at the bottom, not dropped
        for k, row in enumerate(dev):
            ax.loglog(h, row, "o", ms=4, alpha=0.6, label="each direction" if k == 0 else None)
        ax.loglog(h, np.maximum(sc["change"], floor / 100), "-k", lw=1.2, label="median")
        if sc["sigma"] > 0:
            ax.axhline(sc["sigma"], color="tab:red", ls="--", lw=1, label=f"noise floor {sc['sigma']:.2g}")
            ax.axhline(sc["snr"] * sc["sigma"], color="tab:red", ls=":", lw=1, label=f"{sc['snr']:g} x noise floor")
        ax.axvline(r["step"], color="tab:green", ls=":", lw=1.5, label=f"step {r['step']:g}")
        ax.set_xlabel("step, normalised coordinates")
        ax.set_ylabel("|f - mean at the small steps|")
        ax.set_title(r["label"], fontsize=10)
        ax.legend(fontsize=7)
    fig.suptitle("Noise scan at each optimum")
    return save_figure(fig, path)


def report(ws: Workspace, started: float | None = None) -> Path:
    res = read_json(ws.study_dir(NAME) / "results.json")
    sc = ws.scale
    rep = Report("SQP refinement of both optima", ws, NAME)
    rep.status(res, started)
    runs = res.get("runs", {})
    if runs and all("step" not in r for r in runs.values()):  # results from before the noise scan
        step = "step 0.001 (these results predate the noise scan)"
    else:
        step = "the step the noise scan picks" if sc.sqp_step is None else f"step {sc.sqp_step:g}"
    rep.para(scale_note(sc) + f" SLSQP (scipy) inside the variable bounds, at most {sc.sqp_maxiter} iterations, "
             f"forward differences with {step} in normalised coordinates; combination frozen.")
    scanned = {k: r for k, r in runs.items() if "scan" in r}
    if scanned:
        first = next(iter(scanned.values()))["scan"]
        ladder, small, snr = ", ".join(f"{h:g}" for h in first["steps"]), first["small"], first["snr"]
        rep.para(f"Noise scan, before each refinement: the objective from the optimum along {sc.sqp_scan_dirs} "
                 f"random direction(s) (normalised coordinates, into the box where the optimum is on a bound) at "
                 f"steps {ladder}. The steps up to {small:g} give the noise floor (their standard deviation) and the "
                 "optimum's offset from its neighbours (their mean less the optimum's objective: an optimum picked "
                 "among many rough evaluations lies low); the differences take the smallest larger step whose "
                 f"median change stands {snr:g} noise floors clear.")
        rep.table(["optimum", "noise floor, kg", "optimum below its neighbours by, kg", "step", "noise-dominated",
                   "scan evaluations"],
                  [[r["label"], r["scan"]["sigma"], r["scan"]["bias"], r["step"], r["scan"]["noise_dominated"],
                    r["scan"]["n_evals"]] for r in scanned.values()])
    rows = []
    for r in runs.values():
        gain = r.get("gain_in_noise")
        rows.append([r["label"], r["f0"], r["f"], r["f"] - r["f0"], r["improved"],
                     "-" if gain is None else f"{gain:.2f}", r["nit"], r["n_evals"],
                     r["outcome"]["fuel"], r["outcome"]["success"], r["message"]])
    if rows:
        rep.table(["optimum", "f before", "f after", "change", "improved", "gain, noise floors", "SLSQP iterations",
                   "evaluations", "fuel after, kg", "success after", "SLSQP message"], rows)
        if any(r["improved"] and r.get("gain_in_noise") is not None and r["gain_in_noise"] < 2.0
               for r in runs.values()):
            rep.para("An improvement of less than two noise floors is within the roughness of the objective: "
                     "the refined design is a luckier draw as much as a better design.")
    for name, caption in (("noise_scan.png", "Noise scan: change of the objective from each optimum against the "
                           "step, with the noise floor and the step chosen"),
                          ("refinement.png", "Change of each continuous variable, as a share of its range")):
        p = ws.study_dir(NAME) / name
        if p.is_file() and (scanned or name != "noise_scan.png"):  # not a scan left by other results
            rep.figure(p, caption)
    return rep.write()


def main(argv: list[str] | None = None) -> int:
    return main_for(NAME, run, argv)


if __name__ == "__main__":
    from tnmjx.command import exit_process

    exit_process(main())
