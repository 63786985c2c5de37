"""GNN-NavCo benchmark: recommendation latency, training speed, psig20 ranking quality, lambda_cycle study.

(a) Latency of one recommendation step for 100 particles x 30-node subgraphs
    (subgraph sampling, one batched forward pass, least-squares scores,
    argmin), tether-net dimensions (180 combinations, 7 features, 17
    continuous variables); median over ``--reps`` calls.  Latency does not
    depend on the weights, so an untrained network is timed; the SPEC-width
    decoder (128) is timed too.
(b) Training seconds per epoch on a 3,000-sample set (psig20, 100 x 30).
(c) Ranking quality on psig20 (101 combinations, 10 continuous variables):
    trained on 100 subgraphs x 30 nodes, scored on ``--eval`` random 30-node
    subgraphs with fresh contexts: mean Spearman correlation between the
    predicted (Phi) and the true node order, share where the predicted best
    is the true best, share where the true best is in the predicted top 3.
(d) lambda_cycle in {0, 0.003, 1}: validation sign accuracy, edge loss and
    cycle loss at the best checkpoint (losses in the data set's unit, the
    standard deviation of f about each subgraph's mean), plus (c) for each.

Usage::

    python benchmarks/bench_gnn.py [--data ../shared/data] [--threads 1] [--time-limit 90]
        [--out benchmarks/results/bench_gnn.json]

One torch thread is the default: on a shared 2-core machine two threads
were several times slower per training step.
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np
import torch
from scipy.stats import spearmanr

from tnmjx.design import catalogue, variables
from tnmjx.optimize.problems import PSIG20_X_LOWER, PSIG20_X_UPPER, load_psig20, psig20_objective
from tnmjx.recommend import (
    TETHERNET_GROUPS,
    GNNRecommender,
    ModelConfig,
    TrainConfig,
    TrainedModel,
    build_dataset,
    train,
)
from tnmjx.recommend.plots import plot_history

ROOT = Path(__file__).resolve().parents[1]


def latency(decoder_width: int, reps: int) -> dict:
    feats = catalogue.feature_matrix()
    cfg = ModelConfig(7, 17, decoder_width=decoder_width)
    from tnmjx.recommend.model import EdgeFlowNet

    net = EdgeFlowNet(cfg, torch.Generator().manual_seed(0))
    model = TrainedModel(net, feats.min(axis=0), feats.max(axis=0), 1.0)
    reco = GNNRecommender(model, feats, variables.LOWER, variables.UPPER, 30, 14, 17, TETHERNET_GROUPS, 1)
    rng = np.random.default_rng(0)
    x = variables.denormalize(rng.random((100, 17)))
    cached = rng.integers(1, 181, 100)
    for _ in range(3):
        reco(x, cached, rng)
    times = []
    for _ in range(reps):
        t = time.perf_counter()
        reco(x, cached, rng)
        times.append(time.perf_counter() - t)
    return {"decoder_width": decoder_width, "median_ms": 1e3 * float(np.median(times)),
            "q25_ms": 1e3 * float(np.quantile(times, 0.25)), "q75_ms": 1e3 * float(np.quantile(times, 0.75))}


def psig20_objective_normalised(z_all: np.ndarray):
    def objective(nodes: np.ndarray, u: np.ndarray) -> np.ndarray:
        return psig20_objective(z_all[nodes], PSIG20_X_LOWER + (PSIG20_X_UPPER - PSIG20_X_LOWER) * u)

    return objective


def ranking(model: TrainedModel, z_all: np.ndarray, objective, n_eval: int, seed: int) -> dict:
    rng = np.random.default_rng([seed, 123])
    u = rng.random((n_eval, z_all.shape[1]))
    nodes = np.argsort(rng.random((n_eval, z_all.shape[0])), axis=1)[:, :30]
    true = objective(nodes.reshape(-1), np.repeat(u, 30, axis=0)).reshape(n_eval, 30)
    phi = model.node_scores(z_all[nodes], u)
    rho = [spearmanr(p, t).statistic for p, t in zip(phi, true, strict=True)]
    best_true = np.argmin(true, axis=1)
    order = np.argsort(phi, axis=1)
    return {"mean_spearman": float(np.mean(rho)), "top1_share": float(np.mean(order[:, 0] == best_true)),
            "true_best_in_pred_top3_share": float(np.mean(np.any(order[:, :3] == best_true[:, None], axis=1))),
            "n_subgraphs": n_eval}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT / ".." / "shared" / "data"))
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--time-limit", type=float, default=90.0, help="seconds of training per run")
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--eval", type=int, default=300, help="held-out subgraphs for (c)")
    ap.add_argument("--reps", type=int, default=50)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_gnn.json"))
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    out: dict = {"python": platform.python_version(), "torch": torch.__version__, "threads": args.threads,
                 "cpu": platform.processor() or platform.machine()}
    out["latency_100x30"] = {"target_ms": 20.0, "runs": [latency(64, args.reps), latency(128, args.reps)]}
    print("latency", out["latency_100x30"], flush=True)

    data = load_psig20(args.data)
    objective = psig20_objective_normalised(data.z)
    ds = build_dataset(objective, 100, 30, n_combinations=data.n, n_continuous=10, features=data.z,
                       seed=args.seed, metadata={"objective": "cvxnonsep_psig20", "x_bounds": [1.0, 10.0]})
    study = {}
    for lam in (0.0, 0.003, 1.0):
        t = time.perf_counter()
        res = train(ds, TrainConfig(epochs=args.epochs, lambda_cycle=lam, seed=args.seed),
                    time_limit=args.time_limit)
        seconds = time.perf_counter() - t
        rank = ranking(res.model, data.z, objective, args.eval, args.seed)
        study[str(lam)] = {
            "best_epoch": res.best_epoch, "epochs_run": len(res.history), "train_seconds": seconds,
            "val_sign_acc": res.best["sign_acc"], "val_edge_loss": res.best["edge"],
            "val_cycle_loss": res.best["cycle"], "val_cycle_ratio": res.best["cycle_ratio"],
            "init_cycle_loss": res.initial["cycle"], "init_cycle_ratio": res.initial["cycle_ratio"],
            "seconds_per_epoch_median": float(np.median([h["seconds"] for h in res.history])),
            "ranking": rank,
        }
        print(f"lambda_cycle {lam}: {study[str(lam)]}", flush=True)
        if lam == 0.003:
            plot_history(res.history, ROOT / "benchmarks" / "results" / "bench_gnn_curves.png",
                         best_epoch=res.best_epoch, title="psig20, 100 x 30 subgraphs, lambda_cycle 0.003")
    default = study["0.003"]
    out["training"] = {"dataset": "psig20, 100 subgraphs x 30 nodes (3,000 samples), 80/20 split by subgraph",
                       "seconds_per_epoch_median": default["seconds_per_epoch_median"],
                       "time_limit_s": args.time_limit}
    out["psig20_ranking"] = {"targets": {"mean_spearman": 0.80, "top1_share": 0.50}, **default["ranking"]}
    out["lambda_cycle_study"] = study
    out["units"] = "losses in the data set's unit: std of f about each subgraph's mean (training split)"
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
