"""SQP refinement: SLSQP on the continuous variables of both optima, combination frozen (SPEC section 9).

Gradients are forward differences (one batched evaluator call of 17
perturbed designs per gradient) with the scale's step in normalised
coordinates **[choice]**: 1e-3 rather than a step near machine precision,
because a simulated objective is not smooth at that scale (contacts,
ratchet locks).  Reports whether each optimum improved and by how much.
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
    from tnmjx.optimize import refine_design

    budget = Budget() if budget is None else budget
    started = time.monotonic()
    cmp_res = require_complete(ws, "compare")
    sc = ws.scale
    beta, beta_source = ws.beta()
    path = ws.study_dir(NAME) / "results.json"
    old = read_json(path).get("runs", {}) if path.is_file() else {}
    # a refinement is kept only for the optimum it started from: the comparison may have been run again
    runs = {k: v for k, v in old.items()
            if v.get("done") and k in cmp_res["runs"] and v.get("design0") == cmp_res["runs"][k]["best_design"]}
    ev = ws.evaluator(budget, beta=beta)
    try:
        for name in RUNS:
            if name in runs or budget():
                continue
            d0 = Design.from_dict(cmp_res["runs"][name]["best_design"])
            try:
                rr = refine_design(ev, d0, step=sc.sqp_step, maxiter=sc.sqp_maxiter)
            except BudgetExhausted:
                break
            r = rr.result
            ev([rr.design])
            o = ev.last
            runs[name] = {
                "label": LABELS[name], "f0": r.f0, "f": r.f, "v0": r.v0, "v": r.v, "improved": r.improved,
                "n_evals": r.n_evals, "nit": r.nit, "message": r.message, "design0": d0.to_dict(),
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
    p = save_figure(fig, ws.study_dir(NAME) / "refinement.png")
    return [p]


def report(ws: Workspace, started: float | None = None) -> Path:
    res = read_json(ws.study_dir(NAME) / "results.json")
    sc = ws.scale
    rep = Report("SQP refinement of both optima", ws, NAME)
    rep.status(res, started)
    rep.para(scale_note(sc) + f" SLSQP (scipy) inside the variable bounds, at most {sc.sqp_maxiter} iterations, "
             f"forward differences with step {sc.sqp_step:g} in normalised coordinates; combination frozen.")
    rows = []
    for r in res.get("runs", {}).values():
        rows.append([r["label"], r["f0"], r["f"], r["f"] - r["f0"], r["improved"], r["nit"], r["n_evals"],
                     r["outcome"]["fuel"], r["outcome"]["success"], r["message"]])
    if rows:
        rep.table(["optimum", "f before", "f after", "change", "improved", "SLSQP iterations", "evaluations",
                   "fuel after, kg", "success after", "SLSQP message"], rows)
    p = ws.study_dir(NAME) / "refinement.png"
    if p.is_file():
        rep.figure(p, "Change of each continuous variable, as a share of its range")
    return rep.write()


def main(argv: list[str] | None = None) -> int:
    return main_for(NAME, run, argv)


if __name__ == "__main__":
    from tnmjx.command import exit_process

    exit_process(main())
