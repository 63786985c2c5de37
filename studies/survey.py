"""Design-space survey: random designs drawn as the GNN-NavCo data set (SPEC section 8).

p_sg subgraphs of n_sn distinct combinations, each subgraph sharing one
random continuous vector (paper scale: 100 x 30 = 3,000 missions), evaluated
through the evaluation store.  Reports the success rate and failure reasons,
the per-subgraph range (min-max) and median of the objective, and fuel
against the combination's attributes.  Also fixes beta (SPEC section 7:
1.5 x the largest successful fuel mass of the data set) and writes the
training data set with that beta for the training study.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from studies.common import (
    STOPPED_UNREPORTED,
    Budget,
    Report,
    Workspace,
    finish,
    fmt,
    main_for,
    pyplot,
    read_json,
    save_figure,
    scale_note,
    store_throughput,
    write_json,
)
from tnmjx.errors import BudgetExhausted

NAME = "survey"


def dataset_paths(ws: Workspace) -> tuple[Path, Path]:
    """(raw data set with the default beta, training data set with the survey's beta), without suffix."""
    return ws.state_dir / "dataset_raw", ws.state_dir / "dataset"


def designs_of(ds) -> list:
    """The designs of every node of a subgraph data set, subgraph-major (as ``design_objective`` builds them)."""
    return _designs(ds.nodes, ds.x)


def _designs(nodes: np.ndarray, x_unit: np.ndarray) -> list:
    from tnmjx.design import Design, variables

    x = variables.denormalize(np.clip(x_unit, 0.0, 1.0))
    return [Design(tuple(x[s]), int(r) + 1) for s in range(len(nodes)) for r in nodes[s]]


def _rows(designs, sub_node, out: dict[str, np.ndarray], f: np.ndarray) -> list[dict]:
    """One table row per mission: where it sits in the plan, its combination's attributes and its outcome."""
    rows = []
    for i, d in enumerate(designs):
        s, j = sub_node[i]
        rows.append({"subgraph": int(s), "node": int(j), "combination": d.combination, "thruster": d.thruster.number,
                     "material": d.material.number, "N_k": d.shape.n_k, "K_cls": d.shape.k_cls,
                     "fuel": float(out["fuel"][i]), "cqi": float(out["cqi"][i]), "n_locked": int(out["n_locked"][i]),
                     "success": bool(out["success"][i]), "failure": str(out["failure"][i]), "objective": float(f[i]),
                     "wall_time": float(out["wall_time"][i])})
    return rows


def _beta(fuel: np.ndarray, success: np.ndarray) -> tuple[float, str]:
    from tnmjx.evaluate import BETA_DEFAULT, beta_from_fuel

    if np.any(success):
        return beta_from_fuel(fuel, success), "1.5 x the largest successful fuel mass of the data set"
    return BETA_DEFAULT, "the documented default: no capture of the data set succeeded"


def _stored_so_far(ws: Workspace, ev) -> dict:
    """The planned missions already in the evaluation store, for the report of an unfinished survey.

    Reads the store only (nothing is simulated).  The plan is the data set's seeded plan, so the
    stored missions are the first chunks of it (random designs) and the last chunk in part;
    beta is provisional: 1.5 x the largest successful fuel mass so far.
    """
    from tnmjx.design import catalogue
    from tnmjx.evaluate import objective
    from tnmjx.evaluate.keys import key_of
    from tnmjx.recommend.dataset import plan_subgraphs

    sc = ws.scale
    nodes, x = plan_subgraphs(sc.survey_subgraphs, sc.survey_nodes, catalogue.N_COMBINATIONS, 17, sc.seed)
    designs = _designs(nodes, x)
    keys = [key_of(d, ev.scenario, ev.config.sim) for d in designs]
    got = ev.store.get(keys)
    idx = [i for i, k in enumerate(keys) if k in got]
    if not idx:
        return {}
    cols = ("fuel", "cqi", "n_locked", "success", "failure", "wall_time")
    out = {c: np.array([got[keys[i]][c] for i in idx]) for c in cols}
    out["fuel"], out["cqi"] = out["fuel"].astype(float), out["cqi"].astype(float)
    out["success"] = out["success"].astype(bool)
    beta, source = _beta(out["fuel"], out["success"])
    f = objective(out["fuel"], out["cqi"], out["n_locked"], out["success"],
                  dataclasses.replace(ev.config, beta=beta).objective)
    rows = _rows([designs[i] for i in idx], [divmod(i, sc.survey_nodes) for i in idx], out, f)
    return {"rows": rows, "beta": beta, "beta_source": f"provisional: {source} so far",
            "n_subgraphs": sc.survey_subgraphs, "n_nodes": sc.survey_nodes,
            "mission_wall_s_median": float(np.median(out["wall_time"])),
            "throughput": store_throughput(ev.store.batches())}


def _chunk(sc) -> int:
    """Subgraphs the data set saves at a time."""
    return max(1, min(10, sc.survey_subgraphs))


def _unfinished(ws: Workspace, ev) -> dict:
    """The results of an unfinished survey, from the data set file and the evaluation store (no simulation)."""
    from tnmjx.recommend import load_dataset

    sc = ws.scale
    raw_path = dataset_paths(ws)[0]
    n_sub = int(load_dataset(raw_path).done.sum()) if raw_path.with_suffix(".npz").is_file() else 0
    n_total = sc.survey_subgraphs * sc.survey_nodes
    return {"name": NAME, "scale": sc.name, "complete": False,
            "progress": f"{n_sub} of {sc.survey_subgraphs} subgraphs saved to the data set (it saves them in chunks "
                        f"of {_chunk(sc)}), {len(ev.store)} missions in the store (of {n_total} in the data set)",
            **_stored_so_far(ws, ev)}


def refresh(ws: Workspace, res: dict) -> dict:
    """``res`` brought up to date with the store, for ``--report-only``: an unfinished survey's results
    are read again from the data set file and the store.  If they hold more missions than ``res``, the
    run that wrote ``res`` was followed by one that did not write its results (stopped by a signal or
    a crash, or still going), and the report says so; else it keeps what ``res`` says of its run."""
    if res.get("complete"):
        return res
    ev = ws.evaluator()
    try:
        new = _unfinished(ws, ev)
    finally:
        ev.close()
    if len(new.get("rows", ())) <= len(res.get("rows", ())):  # what the run that wrote res had: keep its story
        return {**new, **{k: res[k] for k in ("stopped", "wall_s", "run_log") if k in res}}
    return {**new, "stopped": STOPPED_UNREPORTED}


def run(ws: Workspace, budget: Budget | None = None) -> dict:
    from tnmjx.design import catalogue, reference_scenario
    from tnmjx.evaluate import BETA_DEFAULT, objective
    from tnmjx.evaluate.keys import scenario_json
    from tnmjx.recommend import build_dataset, design_objective, save_dataset

    budget = Budget() if budget is None else budget
    started = time.monotonic()
    sc = ws.scale
    raw_path, train_path = dataset_paths(ws)
    n_total = sc.survey_subgraphs * sc.survey_nodes
    meta = {"scenario": scenario_json(reference_scenario()), "fidelity": sc.fidelity,
            "t_end": sc.t_end, "beta": BETA_DEFAULT, "scale": sc.name}
    ev = ws.evaluator(budget)
    try:
        ds = build_dataset(design_objective(ev), sc.survey_subgraphs, sc.survey_nodes,
                           n_combinations=catalogue.N_COMBINATIONS, n_continuous=17,
                           features=catalogue.feature_matrix(), seed=sc.seed, path=raw_path, metadata=meta,
                           chunk=_chunk(sc), progress=ws.progress)
    except BudgetExhausted:
        try:
            res = _unfinished(ws, ev)
        finally:
            ev.close()
        return finish(ws, sys.modules[__name__], res, started)
    designs = designs_of(ds)
    out = ev(designs)  # every one is in the store now: no simulation
    r = ev.last
    ev.close()
    beta, source = _beta(r.fuel, r.success)
    write_json(ws.state_dir / "beta.json", {"beta": beta, "source": source})
    f = objective(r.fuel, r.cqi, r.n_locked, r.success, dataclasses.replace(ev.config, beta=beta).objective)
    shape = ds.nodes.shape
    train_ds = dataclasses.replace(ds, f=f.reshape(shape), v=np.asarray(out[1]).reshape(shape),
                                   metadata={**ds.metadata, "beta": beta, "beta_source": source})
    save_dataset(train_path, train_ds)
    outcomes = {"fuel": r.fuel, "cqi": r.cqi, "n_locked": r.n_locked, "success": r.success, "failure": r.failure,
                "wall_time": r.wall_time}
    rows = _rows(designs, [divmod(i, sc.survey_nodes) for i in range(len(designs))], outcomes, f)
    res = {"name": NAME, "scale": sc.name, "complete": True, "progress": f"{len(designs)} of {n_total} missions",
           "beta": beta, "beta_source": source, "rows": rows,
           "n_subgraphs": sc.survey_subgraphs, "n_nodes": sc.survey_nodes,
           "mission_wall_s_median": float(np.median(r.wall_time))}
    return finish(ws, sys.modules[__name__], res, started)


def _table(res: dict) -> dict[str, np.ndarray]:
    rows = res["rows"]
    return {k: np.array([row[k] for row in rows]) for k in rows[0]}


def _objective_by_subgraph(t: dict[str, np.ndarray], n_nodes: int) -> np.ndarray:
    """(S, n_nodes) objective of the subgraphs whose every mission is in the table, in plan order."""
    sub = t["subgraph"].astype(int)
    f = t["objective"].astype(float)
    full = [s for s in np.unique(sub) if np.count_nonzero(sub == s) == n_nodes]
    return np.array([f[sub == s] for s in full], dtype=float).reshape(len(full), n_nodes)


def plot(ws: Workspace) -> list[Path]:
    """Per-subgraph objective range and median; fuel against thruster, material, N_k and K_cls."""
    plt = pyplot()

    res = read_json(ws.study_dir(NAME) / "results.json")
    if not res.get("rows"):
        return []
    t = _table(res)
    out = []
    f = _objective_by_subgraph(t, res["n_nodes"])
    n_sub = len(f)
    so_far = "" if res.get("complete") else f", the {n_sub} subgraphs simulated so far"
    lo, hi, med = np.nanmin(f, axis=1), np.nanmax(f, axis=1), np.nanmedian(f, axis=1)
    order = np.argsort(med)
    fig, ax = plt.subplots(figsize=(8, 3.6))
    xs = np.arange(n_sub)
    ax.vlines(xs, lo[order], hi[order], color="tab:blue", lw=2, label="min-max over the subgraph's combinations")
    ax.plot(xs, med[order], "o", color="tab:orange", ms=4, label="median")
    ax.set_yscale("log")
    ax.set_xlabel("subgraph (sorted by median)")
    ax.set_ylabel("objective f_MU")
    ax.set_title(f"objective spread per subgraph (beta = {res['beta']:.3g}{so_far})", fontsize=10)
    ax.legend(fontsize=8)
    p = save_figure(fig, ws.study_dir(NAME) / "subgraph_range.png")
    out.append(p)

    fig, axes = plt.subplots(1, 4, figsize=(12, 3.4), sharey=True)
    ok = t["success"].astype(bool)
    fuel = t["fuel"].astype(float)
    rng = np.random.default_rng(0)
    for ax, attr in zip(axes, ("thruster", "material", "N_k", "K_cls"), strict=True):
        vals = t[attr].astype(int)
        levels = np.unique(vals)
        data = [fuel[vals == lv] for lv in levels]
        ax.boxplot(data, positions=np.arange(len(levels)), widths=0.5, showfliers=False)
        for k, lv in enumerate(levels):
            m = vals == lv
            jitter = k + rng.uniform(-0.15, 0.15, m.sum())
            ax.scatter(jitter, fuel[m], s=8, c=np.where(ok[m], "tab:green", "tab:red"), alpha=0.7)
        ax.set_xticks(np.arange(len(levels)), [str(v) for v in levels])
        ax.set_xlabel(attr)
    axes[0].set_ylabel("fuel, kg (green: success, red: failure)")
    fig.suptitle("fuel against the combination's attributes"
                 + ("" if res.get("complete") else f" ({len(fuel)} missions so far)"))
    p = save_figure(fig, ws.study_dir(NAME) / "fuel_vs_attributes.png")
    out.append(p)
    return out


def report(ws: Workspace, started: float | None = None) -> Path:
    res = read_json(ws.study_dir(NAME) / "results.json")
    sc = ws.scale
    rep = Report("Design-space survey", ws, NAME)
    rep.status(res, started)
    rep.para(scale_note(sc) + f" {sc.survey_subgraphs} subgraphs x {sc.survey_nodes} distinct combinations, "
             "each subgraph with one random continuous vector (SPEC section 8's data set, seeded plan).")
    if not res.get("rows"):
        return rep.write()
    t = _table(res)
    ok = t["success"].astype(bool)
    fail = t["failure"].astype(str)
    n = len(ok)
    if res["complete"]:
        rep.heading("Outcomes")
    else:
        rep.heading("Outcomes so far")
        n_plan = res["n_subgraphs"] * res["n_nodes"]
        rep.para(f"The {n} missions of the data set's plan simulated so far (of {n_plan}):"
                 " the plan is seeded and random, so they are a random part of it, but every figure below will "
                 "change as the survey goes on. beta is provisional until the data set is complete.")
        tp = res.get("throughput") or {}
        if tp.get("per_min"):
            left = n_plan - n
            text = (f"The store committed {tp['per_min']:.2f} missions a minute over its "
                    f"{tp['running_s'] / 3600:.1f} h of running so far (every worker together); at that rate "
                    f"the {left} missions left need about {left / tp['per_min'] / 60:.1f} h.")
            last = tp.get("last_per_min")
            if last and tp["last_running_s"] < tp["running_s"]:
                gap = tp["gap_s"] / 60
                text += (f" Its latest run (told apart by its new Dask workers, or by a pause of more than "
                         f"{gap:.0f} min) "
                         f"committed {last:.2f} a minute over {tp['last_running_s'] / 60:.0f} min "
                         f"({tp['last_missions']} missions): at that rate, {left / last / 60:.1f} h.")
            rep.para(text)
    rep.table(["quantity", "value"], [
        ["missions", n],
        ["success rate", f"{ok.mean():.1%} ({ok.sum()} of {n})"],
        ["failed on thread tension", int((fail == "tension").sum())],
        ["numerical failures", int((fail == "numerical").sum())],
        ["no failure but I_CQI > 2.5 or N_L < 12", int(((fail == "none") & ~ok).sum())],
        ["all 12 segments locked", int((t["n_locked"] == 12).sum())],
        ["median I_CQI", float(np.median(t["cqi"]))],
        ["fuel of the successes, kg (min / median / max)",
         " / ".join(fmt(float(v)) for v in np.percentile(t["fuel"][ok], [0, 50, 100])) if ok.any() else "-"],
        ["beta", f"{res['beta']:.4g} ({res['beta_source']})"],
        ["median wall time per mission, s", res["mission_wall_s_median"]],
    ])
    f = _objective_by_subgraph(t, res["n_nodes"])
    if len(f):
        spread = np.nanmax(f, axis=1) - np.nanmin(f, axis=1)
        rel = spread / np.maximum(np.abs(np.nanmedian(f, axis=1)), 1e-12)
        of = "" if res["complete"] else f" (over the {len(f)} subgraphs whose every mission is done)"
        rep.para(f"Within a subgraph (one continuous design, different combinations) the objective spans "
                 f"{fmt(float(np.median(spread)))} in the median ({fmt(float(np.median(rel)))} times the subgraph's "
                 f"median objective){of}: this spread, not the level, is what the recommender has to learn to rank.")
    for name, cap in (("subgraph_range.png", "Objective range (min-max) and median per subgraph, log scale"),
                      ("fuel_vs_attributes.png", "Fuel against thruster, material, N_k and K_cls")):
        p = ws.study_dir(NAME) / name
        if p.is_file():
            rep.figure(p, cap)
    return rep.write()


def main(argv: list[str] | None = None) -> int:
    return main_for(NAME, run, argv)


if __name__ == "__main__":
    from tnmjx.command import exit_process

    exit_process(main())
