"""Recommender training: GNN-NavCo on the survey's data set, and the lambda_cycle study (SPEC section 8).

One training run per lambda_cycle (SPEC: 0, 0.003, 1) with the same split
and seed; each keeps the checkpoint of its minimum validation edge loss
(``studies/results/state/<scale>/gnn/lambda_<l>/best.pt``).  Reports the
training curves (edge loss, cycle loss, sign accuracy) and a table of the
validation metrics at each best checkpoint.  The comparison study uses the
run with the scale's ``lambda_used`` (SPEC default 0.003).
"""

from __future__ import annotations

import hashlib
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
    relative_path,
    require_complete,
    save_figure,
    scale_note,
    write_json,
)

NAME = "training"


def model_dir(ws: Workspace, lam: float) -> Path:
    return ws.state_dir / "gnn" / f"lambda_{lam:g}"


def model_path(ws: Workspace, lam: float | None = None) -> Path:
    """The checkpoint of the recommender trained with ``lam`` (default: the scale's ``lambda_used``)."""
    return model_dir(ws, ws.scale.lambda_used if lam is None else lam) / "best.pt"


def dataset_digest(ds) -> str:
    """SHA-256 of a data set's plan and values (nodes, contexts, objectives, violations): what a model learnt from."""
    h = hashlib.sha256()
    for a in (ds.nodes, ds.x, ds.f, ds.v):
        arr = np.ascontiguousarray(a)
        h.update(str((arr.dtype.str, arr.shape)).encode())
        h.update(arr.tobytes())
    return h.hexdigest()


def context_free_rankers(ds, train_idx: np.ndarray, val_idx: np.ndarray) -> dict[str, float]:
    """Validation sign accuracy of rankers that ignore the continuous design, as yardsticks for the GNN.

    On the same split as the training (and :func:`tnmjx.recommend.sign_accuracy`'s count: every
    ordered pair of a subgraph's evaluated nodes whose true difference is not zero):

    * ``chance``: 0.5, what a ranker with no information scores;
    * ``combination_mean``: each combination scored by its mean objective, less its subgraph's
      mean, over the training subgraphs it appears in (the average, 0, where it appears in none);
    * ``attribute_levels``: the objective as a sum of one effect per level of each of the seven
      combination attributes (F_max, I_sp, m_T, E_n, rho_n, N_k, K_cls), fitted by least squares
      to the training subgraphs' objectives, attributes and objectives each less their subgraph's
      mean (a subgraph's level is its continuous design's, which this ranker does not model).

    A recommender that scores no better than these has learnt nothing about how the best
    combination depends on the continuous design.
    """
    from tnmjx.recommend import sign_accuracy

    f = np.asarray(ds.f, dtype=float)
    ok = np.isfinite(f) & np.asarray(ds.done, bool)[:, None]
    tr, va = np.asarray(train_idx), np.asarray(val_idx)

    def acc(score: np.ndarray) -> float:
        p = score[ds.nodes[va]]
        t = np.where(ok[va], f[va], 0.0)
        return float(sign_accuracy(p[:, :, None] - p[:, None, :], t[:, :, None] - t[:, None, :], ok[va]))

    # within each subgraph only differences count: objectives (and attributes) less their subgraph's mean
    n_comb = len(ds.features)
    ok_tr = ok[tr]
    cnt = np.maximum(ok_tr.sum(1), 1)
    y_sub = np.where(ok_tr, f[tr], 0.0)
    y = (y_sub - (y_sub.sum(1) / cnt)[:, None])[ok_tr]
    nodes_tr = ds.nodes[tr][ok_tr]
    count = np.bincount(nodes_tr, minlength=n_comb)
    mean = np.bincount(nodes_tr, weights=y, minlength=n_comb) / np.maximum(count, 1)  # 0 (average) where unseen

    levels = [(ds.features[:, k][:, None] == np.unique(ds.features[:, k])[None, :]).astype(float)
              for k in range(ds.features.shape[1])]
    onehot = np.hstack(levels)  # (K, sum of the attributes' level counts)
    a_sub = np.where(ok_tr[:, :, None], onehot[ds.nodes[tr]], 0.0)
    a = (a_sub - (a_sub.sum(1) / cnt[:, None])[:, None, :])[ok_tr]
    w = np.linalg.lstsq(a, y, rcond=None)[0] if y.size else np.zeros(onehot.shape[1])
    return {"chance": 0.5, "combination_mean": acc(mean), "attribute_levels": acc(onehot @ w)}


def run(ws: Workspace, budget: Budget | None = None) -> dict:
    import torch

    from studies.survey import dataset_paths
    from tnmjx.recommend import TrainConfig, load_dataset, train
    from tnmjx.recommend.train import split_indices

    budget = Budget() if budget is None else budget
    started = time.monotonic()
    require_complete(ws, "survey")
    sc = ws.scale
    ds = load_dataset(dataset_paths(ws)[1])
    path = ws.study_dir(NAME) / "results.json"
    res = read_json(path) if path.is_file() else {}
    runs = {float(k): v for k, v in res.get("runs", {}).items()}
    digest = dataset_digest(ds)
    # a run only counts as done when it finished its epochs or stopped early (not when the budget cut
    # it), on this data set, and its checkpoint is there: a fresh checkout has the reports but not the
    # state (the quick scale's is not committed), and a survey run again may have changed the data set
    torch.set_num_threads(max(1, torch.get_num_threads()))
    for lam in sc.lambdas:
        r = runs.get(lam, {})
        if r.get("done") and r.get("dataset_digest") == digest and model_path(ws, lam).is_file():
            continue
        if budget():
            break
        if r.get("done"):
            why = ("the data set differs from the one it was trained on" if r.get("dataset_digest") != digest
                   else "its checkpoint is missing")
            print(f"training: lambda_cycle = {fmt(lam)}: {why}; training again", file=sys.stderr)
        cfg = TrainConfig(epochs=sc.epochs, patience=sc.patience, lambda_cycle=lam, seed=sc.seed)
        limit = None if budget.minutes is None else budget.remaining
        tr = train(ds, cfg, out_dir=model_dir(ws, lam), time_limit=limit, progress=False)
        n_ep = len(tr.history)
        early = sc.patience > 0 and n_ep - tr.best_epoch >= sc.patience
        runs[lam] = {
            "lambda_cycle": lam, "epochs_run": n_ep, "best_epoch": tr.best_epoch, "best": tr.best,
            "initial": tr.initial, "history": list(tr.history), "checkpoint": relative_path(tr.checkpoint, ws.results),
            "seconds": float(sum(h["seconds"] for h in tr.history)),
            "stopped": "early stopping" if early else ("epoch budget" if n_ep >= sc.epochs else "wall-clock budget"),
            "done": bool(early or n_ep >= sc.epochs),
            "n_train": len(tr.train_idx), "n_val": len(tr.val_idx), "dataset_digest": digest,
        }
        write_json(path, {"name": NAME, "scale": sc.name, "complete": False, "progress": "", "runs": runs})
    n_done = sum(1 for lam in sc.lambdas if runs.get(lam, {}).get("done"))
    tr_idx, va_idx = split_indices(ds.n_subgraphs, TrainConfig().val_fraction, sc.seed)  # train()'s split
    res = {"name": NAME, "scale": sc.name, "complete": n_done == len(sc.lambdas),
           "progress": f"{n_done} of {len(sc.lambdas)} training runs", "runs": runs,
           "context_free": context_free_rankers(ds, tr_idx, va_idx),
           "dataset": {"subgraphs": ds.n_subgraphs, "nodes": ds.n_nodes, "beta": ds.metadata.get("beta")}}
    return finish(ws, sys.modules[__name__], res, started)


def plot(ws: Workspace) -> list[Path]:
    """Edge loss, cycle loss and sign accuracy per epoch, one line per lambda_cycle."""
    plt = pyplot()

    res = read_json(ws.study_dir(NAME) / "results.json")
    runs = res.get("runs", {})
    if not runs:
        return []
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4))
    for k, (key, r) in enumerate(sorted(runs.items(), key=lambda kv: float(kv[0]))):
        h = r["history"]
        ep = [e["epoch"] for e in h]
        lab = f"lambda = {float(key):g}"
        c = f"C{k}"  # one colour per lambda_cycle in every panel, as the legend says
        axes[0].plot(ep, [e["val_edge"] for e in h], color=c, label=lab + " (val)")
        axes[0].plot(ep, [e["train_edge"] for e in h], color=c, ls=":", alpha=0.6)
        axes[1].plot(ep, [e["val_cycle"] for e in h], color=c, label=lab)
        axes[2].plot(ep, [e["val_sign_acc"] for e in h], color=c, label=lab)
        for ax in axes:
            ax.axvline(r["best_epoch"], color=c, lw=0.5, ls="--")
    axes[0].set_ylabel("edge loss (val solid, train dotted)")
    axes[1].set_ylabel("cycle loss (val)")
    axes[2].set_ylabel("sign accuracy (val)")
    for ax in axes:
        ax.set_xlabel("epoch")
    axes[0].set_yscale("log")
    axes[1].set_yscale("symlog", linthresh=1e-6)
    axes[2].legend(fontsize=8)
    fig.suptitle("GNN-NavCo training (dashed: best checkpoint)")
    p = save_figure(fig, ws.study_dir(NAME) / "training_curves.png")
    return [p]


def report(ws: Workspace, started: float | None = None) -> Path:
    res = read_json(ws.study_dir(NAME) / "results.json")
    rep = Report("Recommender training (GNN-NavCo)", ws, NAME)
    rep.status(res, started)
    sc = ws.scale
    ds = res.get("dataset", {})
    rep.para(scale_note(sc) + f" Data set: the survey's {ds.get('subgraphs')} subgraphs x {ds.get('nodes')} "
             f"nodes, beta = {fmt(ds.get('beta'))}; split by subgraph (20 % validation); AdamW, Huber edge loss, "
             f"up to {sc.epochs} epochs with early-stopping patience {sc.patience}.")
    runs = res.get("runs", {})
    rows = []
    for key, r in sorted(runs.items(), key=lambda kv: float(kv[0])):
        b = r["best"]
        rows.append([f"{float(key):g}", b["sign_acc"], b["edge"], b["cycle"], r["best_epoch"], r["epochs_run"],
                     r["stopped"], r["seconds"]])
    rep.heading("lambda_cycle study (validation metrics at the best checkpoint)")
    rep.table(["lambda_cycle", "sign accuracy", "edge loss", "cycle loss", "best epoch", "epochs", "stopped by",
               "seconds"], rows)
    rep.para("The network's edge flow is antisymmetric by construction (f_hat(i, j) = g(i, j) - g(j, i)), so the "
             "cycle loss measures how far the predicted differences are from the differences of node scores; "
             "the losses are in the data set's normalised unit.")
    cf = res.get("context_free")
    used = next((r for k, r in runs.items() if float(k) == sc.lambda_used), None)
    if cf and used:
        gnn = used["best"]["sign_acc"]
        best_key, best = max(runs.items(), key=lambda kv: kv[1]["best"]["sign_acc"])
        yard = max(cf["combination_mean"], cf["attribute_levels"])
        rep.heading("Against rankers that ignore the continuous design")
        rep.table(["ranker", "validation sign accuracy"], [
            ["chance", cf["chance"]],
            ["each combination's mean objective (less its subgraph's mean) over the training subgraphs",
             cf["combination_mean"]],
            ["one additive effect per level of each combination attribute (least squares)", cf["attribute_levels"]],
            [f"GNN-NavCo, lambda_cycle = {sc.lambda_used:g} (the one the comparison uses)", gnn],
            [f"GNN-NavCo, best of the lambda_cycle runs (lambda_cycle = {float(best_key):g})",
             best["best"]["sign_acc"]],
        ])
        verdict = ("learns little beyond it" if gnn - yard < 0.05 else "learns how the ranking depends on it")
        h = used["history"]
        val_drop = 1.0 - used["best"]["edge"] / h[0]["val_edge"] if h and h[0]["val_edge"] > 0 else float("nan")
        tr_drop = 1.0 - h[-1]["train_edge"] / h[0]["train_edge"] if h and h[0]["train_edge"] > 0 else float("nan")
        rep.para(f"On the same validation subgraphs the GNN the comparison uses scores {fmt(gnn)} against "
                 f"{fmt(yard)} for the better ranker that never sees the continuous design: it {verdict} "
                 f"({fmt(gnn - yard)} above it, {fmt(gnn - 0.5)} above chance). The study describes a recommender "
                 "that ranks combinations for a given continuous design; where the margin is small, what GNN-aided "
                 "MDPSO receives is close to a fixed preference among the attributes, and the comparison's result "
                 f"should be read with that in mind. In that run the validation edge loss fell {val_drop:.1%} from "
                 f"its first epoch to the best checkpoint, the training edge loss {tr_drop:.1%} by the last epoch"
                 + (f": with {used.get('n_train')} training contexts in a 17-dimensional continuous space, and an "
                    "objective that jumps by beta between a success and a failure, the network fits the training "
                    "subgraphs far faster than it generalises to new continuous designs."
                    if tr_drop > 2 * val_drop else "."))
    if sc.survey_subgraphs < 20:
        rep.para(f"At this scale the data set has only {ds.get('subgraphs')} subgraphs: the metrics show that "
                 "the pipeline runs, not what the recommender can learn.")
    p = ws.study_dir(NAME) / "training_curves.png"
    if p.is_file():
        rep.figure(p, "Validation edge loss, cycle loss and sign accuracy per epoch")
    return rep.write()


def main(argv: list[str] | None = None) -> int:
    return main_for(NAME, run, argv)


if __name__ == "__main__":
    from tnmjx.command import exit_process

    exit_process(main())
