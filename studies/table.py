"""Design table: the baseline and both optima side by side, the fuel ratio, and renders of the optimum.

Continuous and combinatorial variables and the outcomes of the baseline
design and of the optima of the integer-coded and the GNN-aided MDPSO (the
SQP-refined ones where the refinement study has run and improved them), the
fuel ratio optimized / baseline, and the best optimum's capture rendered like
the baseline's (key frames and an mp4).  The report closes with what differs
from what the study describes.  On a comparison that has not finished (at
paper scale it runs for days) the table is provisional: the best designs so
far, marked incomplete, written again by a later run.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from studies.common import (
    Budget,
    Report,
    Workspace,
    capture,
    design_row,
    finish,
    fmt,
    load_results,
    main_for,
    pyplot,
    read_json,
    require_complete,
    save_figure,
    scale_note,
)

NAME = "table"


def _better(a: dict, b: dict) -> bool:
    """Feasibility-first: is outcome a better than b?"""
    return (a["v"], a["f"]) < (b["v"], b["f"])


def _baseline_scored(base: dict, evaluator) -> dict:
    """The baseline's objective and violation with the evaluator's beta, from the baseline study's mission
    (a recorded trajectory changes no outcome: test_table_scores_the_baseline_as_the_store_would), so the
    table does not simulate it again; through the store when that record lacks a field."""
    from tnmjx.evaluate import objective
    from tnmjx.evaluate.objective import violation

    o = base.get("outcome", {})
    names = ("fuel", "cqi", "n_locked", "success", "failure")
    if all(k in o for k in names):
        oc = evaluator.config.objective
        f = objective([o["fuel"]], [o["cqi"]], [o["n_locked"]], [o["success"]], oc)[0]
        v = violation([o["cqi"]], [o["n_locked"]], oc)[0]
        return {"f": float(f), "v": float(v), "outcome": {k: o[k] for k in names}}
    return _scored(base["design"], evaluator)


def _scored(design: dict, evaluator) -> dict:
    """``design``'s objective, violation and outcome through the evaluator (a store lookup when stored)."""
    from tnmjx.design import Design

    evaluator([Design.from_dict(design)])
    r = evaluator.last
    return {"f": float(r.objective[0]), "v": float(r.violation[0]),
            "outcome": {"fuel": float(r.fuel[0]), "cqi": float(r.cqi[0]), "n_locked": int(r.n_locked[0]),
                        "success": bool(r.success[0]), "failure": str(r.failure[0])}}


def _comparison(ws: Workspace) -> dict:
    """The comparison's results: finished, or unfinished with a best design of each run so far (a
    provisional table, its renders included, for a comparison that runs for days).

    Raises:
        DesignError: the comparison has not run, or a run has not finished its first iteration.
    """
    from studies.compare import LABELS, RUNS
    from tnmjx.errors import DesignError

    res = load_results(ws, "compare")
    waiting = [LABELS[n] for n in RUNS if "best_design" not in res.get("runs", {}).get(n, {})]
    if not res.get("complete") and waiting:
        raise DesignError("study", f"the 'compare' study at scale {ws.scale.name!r} has no best design of "
                          f"{' and '.join(waiting)} yet ({res.get('progress', 'incomplete')})",
                          f"rerun `tnmjx study compare --scale {ws.scale.name}` to resume it")
    return res


def run(ws: Workspace, budget: Budget | None = None) -> dict:
    from studies.compare import LABELS, RUNS
    from tnmjx.design import Design

    budget = Budget() if budget is None else budget
    started = time.monotonic()
    base = require_complete(ws, "baseline")
    cmp_res = _comparison(ws)
    ref_path = Path(ws.results) / "refine" / ws.scale.name / "results.json"
    refined = read_json(ref_path).get("runs", {}) if ref_path.is_file() else {}
    beta, _ = ws.beta()
    columns = {"baseline": {"label": "baseline", "design": base["design"], "source": "SPEC section 6"}}
    ev = ws.evaluator(budget, beta=beta)
    try:
        for name in RUNS:
            r = cmp_res["runs"][name]
            d, source = r["best_design"], f"{LABELS[name]} optimum"
            if name in refined and refined[name]["improved"]:
                d, source = refined[name]["design"], f"{LABELS[name]} optimum after SQP"
            # stored already unless refined
            columns[name] = {"label": LABELS[name], "design": d, "source": source, **_scored(d, ev)}
        columns["baseline"].update(_baseline_scored(base, ev))
    finally:
        ev.close()
    best = min(RUNS, key=lambda n: (columns[n]["v"], columns[n]["f"]))
    shot = capture(ws, NAME, Design.from_dict(columns[best]["design"]), "optimum")
    fuel0 = columns["baseline"]["outcome"]["fuel"]
    for name in RUNS:
        columns[name]["fuel_ratio"] = columns[name]["outcome"]["fuel"] / fuel0 if fuel0 > 0 else None
    res = {"name": NAME, "scale": ws.scale.name, "complete": bool(cmp_res["complete"]),
           "progress": "table and renders written" if cmp_res["complete"] else
           f"a provisional table and renders of the best designs so far ({cmp_res.get('progress', '')})",
           "columns": columns, "best": best, "optimum_capture": shot, "baseline_renders": base["renders"],
           "compare": {n: {k: cmp_res["runs"][n].get(k) for k in ("n_iter", "n_evals", "stop_reason", "convergence",
                                                                 "n_evals_with_dataset", "wall_s", "f", "feasible",
                                                                 "history")}
                       for n in RUNS},
           "compare_complete": cmp_res["complete"], "n_dataset": cmp_res["n_dataset"],
           # the refinement's noise scan at each optimum it started from
           "noise": {n: {k: refined[n]["scan"][k] for k in ("sigma", "bias", "small")} for n in RUNS
                     if "scan" in refined.get(n, {}) and refined[n]["design0"] == cmp_res["runs"][n]["best_design"]}}
    if not cmp_res["complete"]:
        res["stopped"] = "The optimizer comparison has not finished"
        res["resume"] = (f"run `tnmjx study compare --scale {ws.scale.name}` to go on with it, then this study "
                         "again for the final table")
    return finish(ws, sys.modules[__name__], res, started)


def plot(ws: Workspace) -> list[Path]:
    """Fuel and objective of the three designs."""
    plt = pyplot()

    from studies.compare import RUNS

    res = read_json(ws.study_dir(NAME) / "results.json")
    cols = res["columns"]
    names = ["baseline", *RUNS]
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.2))
    axes[0].bar(range(len(names)), [cols[n]["outcome"]["fuel"] for n in names],
                color=["tab:green" if cols[n]["outcome"]["success"] else "tab:red" for n in names])
    axes[0].set_ylabel("fuel, kg (green: success)")
    axes[1].bar(range(len(names)), [cols[n]["f"] for n in names], color="tab:blue")
    axes[1].set_ylabel("objective f_MU")
    axes[1].set_yscale("log")
    for ax in axes:
        ax.set_xticks(range(len(names)), [cols[n]["label"] for n in names], rotation=15, fontsize=8)
    p = save_figure(fig, ws.study_dir(NAME) / "designs.png")
    return [p]


def report(ws: Workspace, started: float | None = None) -> Path:
    from studies.compare import LABELS, RUNS, convergence_compared, iterations_at
    from tnmjx.design import Design, variables

    res = read_json(ws.study_dir(NAME) / "results.json")
    cols = res["columns"]
    names = ["baseline", *RUNS]
    rep = Report("Design table: baseline and optima", ws, NAME)
    rep.status(res, started)
    rep.para(scale_note(ws.scale))
    if not res["compare_complete"]:
        rep.para(f"The optimizer comparison has not finished: {iterations_at(res['compare'])}. The optima "
                 "below are the best designs found so far, and the table, the fuel ratio and the renders will "
                 "change as it goes on.")
    rows = {n: design_row(Design.from_dict(cols[n]["design"])) for n in names}
    header = ["variable"] + [cols[n]["label"] for n in names]
    table = []
    for v in variables.CONTINUOUS:
        table.append([f"{v.name}, {v.unit}"] + [rows[n][v.name] for n in names])
    for k in ("combination", "thruster", "material", "N_k", "K_cls"):
        table.append([k] + [rows[n][k] for n in names])
    for k, lab in (("fuel", "fuel, kg"), ("cqi", "I_CQI"), ("n_locked", "N_L"), ("success", "success"),
                   ("failure", "failure")):
        table.append([lab] + [cols[n]["outcome"][k] for n in names])
    table.append(["objective f_MU"] + [cols[n]["f"] for n in names])
    table.append(["fuel ratio optimized / baseline"] + [cols[n].get("fuel_ratio") for n in names])
    table.append(["source"] + [cols[n]["source"] for n in names])
    rep.heading("Designs")
    rep.table(header, table)
    p = ws.study_dir(NAME) / "designs.png"
    if p.is_file():
        rep.figure(p, "Fuel and objective of the baseline and the optima")

    rep.heading("Renders")
    for label, shot in (("baseline", {"renders": res["baseline_renders"]}),
                        (f"optimum ({LABELS[res['best']]})", res["optimum_capture"])):
        rr = shot["renders"]
        for f, t in zip(rr["frames"], rr["frame_times"], strict=True):
            rep.figure(ws.result_file(f), f"{label}, t = {fmt(t, 3)} s")

    rep.heading("Where tnmjx differs from the study")
    c = res["compare"]
    notes = []
    b = cols[res["best"]]
    notes.append(f"The best optimum uses combination {rows[res['best']]['combination']} (thruster "
                 f"{rows[res['best']]['thruster']}, material {rows[res['best']]['material']}, N_k "
                 f"{rows[res['best']]['N_k']}, K_cls {rows[res['best']]['K_cls']}) and burns "
                 f"{fmt(b['outcome']['fuel'])} kg, {fmt(b.get('fuel_ratio'))} x the baseline's "
                 f"{fmt(cols['baseline']['outcome']['fuel'])} kg.")
    notes.append(_optima_compared(rows, cols))
    if res.get("noise"):
        notes.append(_noise_text(res["noise"], cols))
    if not cols["baseline"]["outcome"]["success"]:
        notes.append(f"The baseline itself is not a success in tnmjx (N_L = {cols['baseline']['outcome']['n_locked']}"
                     " of 12 at reference fidelity), so the fuel ratio compares a successful optimum with a "
                     "baseline that wraps the debris but does not close; the study counts its baseline as a capture.")
    conv = {n: (c[n].get("convergence") or {}) for n in RUNS}
    if all(conv.values()) and not res["compare_complete"]:
        notes.append(
            f"Convergence cannot be judged yet, as the comparison has not finished: {iterations_at(c)}. See the "
            "comparison's report for the best objective so far against iterations and evaluations.")
    elif all(conv.values()):
        notes.append(convergence_compared(c, res["n_dataset"], before_sqp=True))
    if ws.scale.name != "paper":
        notes.append(f"This is the `{ws.scale.name}` scale: the swarm, the iteration budget and the data set are far "
                     "below the study's (population 100, 200 iterations, 3,000 missions), so these optima say "
                     "little about the study's claims.")
    notes.append("Modelling choices that may move the numbers (SPEC's [choice] items): threads as tension-only "
                 "spring-dampers at their real stiffness, a force-limited closing winch with ratchet locks, MuJoCo "
                 "soft contacts with a cylinder debris; the study's simulator and its contact model differ.")
    rep.bullets(notes)
    return rep.write()


def _noise_text(noise: dict, cols: dict) -> str:
    """What the refinement's noise scan says of the optima's objectives: the noise floor, how far each
    optimum lies below (or above) its neighbours, against MDPSO's stall tolerance, and the two optima's fuel gap
    in noise floors."""
    from studies.compare import LABELS
    from tnmjx.optimize import MDPSOParams

    def times(x: float) -> str:
        return f"{x:,.0f} times" if x >= 10 else f"{x:.2g} times"

    def side(bias: float) -> str:
        return f"{fmt(abs(bias), 2)} kg {'below' if bias >= 0 else 'above'} the mean of its neighbours"

    each = "; ".join(f"{LABELS[n]} {fmt(z['sigma'], 2)} kg, its optimum {side(z['bias'])}" for n, z in noise.items())
    floor = max(z["sigma"] for z in noise.values())
    tol = MDPSOParams().stall_tol
    text = ("The objective is rough at small scales (a change of a design in its last digits changes the contact "
            "sequence, and the fuel with it): the refinement's noise scan puts its noise floor, the standard "
            f"deviation of the objective within {next(iter(noise.values()))['small']:g} of a variable's range "
            f"of each optimum, at {each}. An optimum picked among many such evaluations tends to be a favourable "
            "draw, lying below its neighbours, its objective optimistic by about as much")
    if floor > 0:
        text += f"; MDPSO's stall tolerance of {tol:g} kg is {times(tol / floor)} the larger noise floor."
        if len(noise) == 2 and all(n in cols for n in noise):
            gap = abs(cols["integer"]["outcome"]["fuel"] - cols["gnn"]["outcome"]["fuel"])
            text += f" The two optima's fuel differs by {times(gap / floor)} it."
    else:
        text += "."
    return text


def _optima_compared(rows: dict, cols: dict) -> str:
    """How far apart the two optima are: continuous variables (as a share of each one's range), the
    combination's attributes, and the fuel."""
    import numpy as np

    from studies.compare import LABELS
    from tnmjx.design import variables

    span = variables.UPPER - variables.LOWER
    gap = np.array([abs(rows["integer"][v.name] - rows["gnn"][v.name]) for v in variables.CONTINUOUS]) / span
    worst = variables.CONTINUOUS[int(np.argmax(gap))].name
    differ = [k for k in ("thruster", "material", "N_k", "K_cls") if rows["integer"][k] != rows["gnn"][k]]
    f_int, f_gnn = cols["integer"]["outcome"]["fuel"], cols["gnn"]["outcome"]["fuel"]
    fuel_gap = abs(f_int - f_gnn)
    text = (f"The two optima's continuous variables differ by at most {100 * gap.max():.2g} % of a variable's range "
            f"({worst}); their combinations ({rows['integer']['combination']} and {rows['gnn']['combination']}) "
            + (f"differ in {', '.join(differ)}" if differ else "are the same")
            + f"; their fuel by {fmt(fuel_gap, 3)} kg ({100 * fuel_gap / max(f_int, f_gnn):.2g} %).")
    if gap.max() < 0.05:
        text += (" Both runs start from one seeded population, and a particle at its own and the swarm's best "
                 "moves by its momentum alone (MDPSO's pulls towards the bests vanish there, whatever the random "
                 "draws), so both runs can carry the same particle of that population to nearly the same place; "
                 f"the combination the {LABELS['gnn']} run's recommender picks then changes the fuel little, "
                 "the continuous variables setting the MUs' reference paths.")
    return text


def main(argv: list[str] | None = None) -> int:
    return main_for(NAME, run, argv)


if __name__ == "__main__":
    from tnmjx.command import exit_process

    exit_process(main())
