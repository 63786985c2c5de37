"""GNN-NavCo benchmark: recommendation latency, training speed, psig20 ranking quality, lambda_cycle study.

(a) Latency of one recommendation step for 100 particles x 30-node subgraphs
    (subgraph sampling, one batched network evaluation, least-squares scores,
    argmin), tether-net dimensions (180 combinations, 7 features, 17
    continuous variables), for torch threads 1 and 2 and decoder widths 64
    (default), 128 and 32, each as
      - ``reference``: the full forward pass (f_hat on all pairs) and
        :func:`least_squares_scores` (what the recommender ran before the fast path);
      - ``fast``: :meth:`EdgeFlowNet.node_potentials` (exact rewrite, float32; the default);
      - ``fast_bf16``: the same with bfloat16 GEMMs in the pair decoder;
      - ``compiled`` / ``compiled_bf16``: the pair decoder through ``torch.compile``.
    All variants of one thread count run interleaved in one process (a round =
    one call of each), so background load hits them alike; medians and interquartile ranges over
    ``--reps`` rounds, the ratio is reference median / variant median at the
    same width and thread count.  Latency does not depend on the weights, so
    untrained networks are timed.
(b) Training seconds per epoch on a 3,000-sample set (psig20, 100 x 30).
(c) Ranking quality on psig20 (101 combinations, 10 continuous variables):
    trained on 100 subgraphs x 30 nodes, scored on ``--eval`` random 30-node
    subgraphs with fresh contexts: mean Spearman correlation between the
    predicted (Phi) and the true node order, share where the predicted best
    is the true best, share where the true best is in the predicted top 3;
    for the default model also with each inference variant of (a), and for a
    model with decoder width 32 trained the same way.
(d) lambda_cycle in {0, 0.003, 1}: validation sign accuracy, edge loss and
    cycle loss at the best checkpoint (losses in the data set's unit, the
    standard deviation of f about each subgraph's mean), plus (c) for each.

Usage::

    python benchmarks/bench_gnn.py [--data ../shared/data] [--threads 1] [--time-limit 90]
        [--latency-only] [--reps 30] [--out benchmarks/results/bench_gnn.json]

``--latency-only`` runs (a) and replaces only the latency section of an
existing ``--out`` file.  ``--threads`` is the torch thread count of
training and scoring: on a shared 2-core machine two threads were several
times slower per training step.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch
from _common import load_average
from scipy.stats import spearmanr

from tnmjx.design import catalogue, variables
from tnmjx.fileio import write_atomic
from tnmjx.optimize.problems import PSIG20_X_LOWER, PSIG20_X_UPPER, load_psig20, psig20_objective
from tnmjx.recommend import (
    TETHERNET_GROUPS,
    EdgeFlowNet,
    GNNRecommender,
    ModelConfig,
    TrainConfig,
    TrainedModel,
    build_dataset,
    train,
)
from tnmjx.recommend.plots import plot_history

ROOT = Path(__file__).resolve().parents[1]


#: (name, GNNRecommender precision, compiled); "reference" is the forward pass + least squares.
VARIANTS: tuple[tuple[str, str, bool], ...] = (
    ("reference", "float32", False), ("fast", "float32", False), ("fast_bf16", "bfloat16", False),
    ("compiled", "float32", True), ("compiled_bf16", "bfloat16", True),
)


class _ReferenceRecommender(GNNRecommender):
    """The recommender with the reference scores: the full forward pass and least squares on its flow."""

    def rank(self, x: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        return self.model.node_scores(self.z_norm[nodes], self.context(x), normalized=True, fast=False)


def _cpu_bf16_flags() -> dict:
    try:
        flags = set(next(line for line in Path("/proc/cpuinfo").read_text().splitlines()
                         if line.startswith("flags")).split(":", 1)[1].split())
    except (OSError, StopIteration):
        return {}
    return {f: f in flags for f in ("avx512_bf16", "amx_bf16", "amx_tile")}


def latency(widths: tuple[int, ...], threads: tuple[int, ...], reps: int, variants=VARIANTS) -> dict:
    """(a): every (width, threads, variant) timed interleaved, ``reps`` rounds."""
    import torch._dynamo

    # one compiled graph per (width, precision, thread count): more than dynamo's default limit of 8
    torch._dynamo.config.recompile_limit = max(torch._dynamo.config.recompile_limit, 4 * len(widths) * len(threads))
    feats = catalogue.feature_matrix()
    rng = np.random.default_rng(0)
    x = variables.denormalize(rng.random((100, 17)))
    cached = rng.integers(1, 181, 100)
    cases = []
    for width in widths:
        net = EdgeFlowNet(ModelConfig(7, 17, decoder_width=width), torch.Generator().manual_seed(0))
        model = TrainedModel(net, feats.min(axis=0), feats.max(axis=0), 1.0)
        for th in threads:
            for name, precision, compiled in variants:
                cls = _ReferenceRecommender if name == "reference" else GNNRecommender
                reco = cls(model, feats, variables.LOWER, variables.UPPER, 30, 14, 17, TETHERNET_GROUPS, 1,
                           precision=precision, compiled=compiled)
                cases.append({"decoder_width": width, "threads": th, "variant": name, "reco": reco, "times": []})
    torch_threads = torch.get_num_threads()
    load_before = load_average()
    for case in cases:  # warm-up, compilation included
        torch.set_num_threads(case["threads"])
        t = time.perf_counter()
        case["reco"](x, cached, rng)
        case["first_call_s"] = time.perf_counter() - t
        for _ in range(2):
            case["reco"](x, cached, rng)
    # rounds interleave the variants of one thread count; the thread count changes only between
    # blocks of rounds (torch.set_num_threads rebuilds the thread pool, which would be timed too)
    for th in threads:
        same = [case for case in cases if case["threads"] == th]
        torch.set_num_threads(th)
        for case in same:
            case["reco"](x, cached, rng)
        for _ in range(reps):
            for case in same:
                t = time.perf_counter()
                case["reco"](x, cached, rng)
                case["times"].append(time.perf_counter() - t)
    torch.set_num_threads(torch_threads)
    runs = []
    for case in cases:
        ms = 1e3 * np.asarray(case["times"])
        q25, med, q75 = (float(v) for v in np.quantile(ms, [0.25, 0.5, 0.75]))
        runs.append({"decoder_width": case["decoder_width"], "threads": case["threads"], "variant": case["variant"],
                     "median_ms": med, "q25_ms": q25, "q75_ms": q75, "iqr_ms": q75 - q25,
                     "first_call_s": case["first_call_s"]})
    for run in runs:
        ref = next(r for r in runs if r["variant"] == "reference" and r["decoder_width"] == run["decoder_width"]
                   and r["threads"] == run["threads"])
        run["ratio_to_reference"] = ref["median_ms"] / run["median_ms"]
    return {"target_ms": 20.0, "particles": 100, "subgraph_nodes": 30, "reps": reps,
            "default_decoder_width": ModelConfig(7, 17).decoder_width, "cpu_bf16": _cpu_bf16_flags(),
            "load_average_1min": {"before": load_before, "after": load_average()},
            "variants": {name: {"precision": p, "compiled": c} for name, p, c in variants}, "runs": runs,
            "meets_target": [{k: r[k] for k in ("decoder_width", "threads", "variant", "median_ms")}
                             for r in runs if r["median_ms"] <= 20.0]}


def psig20_objective_normalised(z_all: np.ndarray):
    def objective(nodes: np.ndarray, u: np.ndarray) -> np.ndarray:
        return psig20_objective(z_all[nodes], PSIG20_X_LOWER + (PSIG20_X_UPPER - PSIG20_X_LOWER) * u)

    return objective


def ranking(model: TrainedModel, z_all: np.ndarray, objective, n_eval: int, seed: int, **score_kw) -> dict:
    rng = np.random.default_rng([seed, 123])
    u = rng.random((n_eval, z_all.shape[1]))
    nodes = np.argsort(rng.random((n_eval, z_all.shape[0])), axis=1)[:, :30]
    true = objective(nodes.reshape(-1), np.repeat(u, 30, axis=0)).reshape(n_eval, 30)
    phi = model.node_scores(z_all[nodes], u, **score_kw)
    rho = [spearmanr(p, t).statistic for p, t in zip(phi, true, strict=True)]
    best_true = np.argmin(true, axis=1)
    order = np.argsort(phi, axis=1)
    return {"mean_spearman": float(np.mean(rho)), "top1_share": float(np.mean(order[:, 0] == best_true)),
            "true_best_in_pred_top3_share": float(np.mean(np.any(order[:, :3] == best_true[:, None], axis=1))),
            "n_subgraphs": n_eval}


def ranking_variants(model: TrainedModel, z_all: np.ndarray, objective, n_eval: int, seed: int) -> dict:
    """(c) of one model with every inference variant of (a), and the largest score difference to the reference."""
    rng = np.random.default_rng([seed, 123])
    u = rng.random((n_eval, z_all.shape[1]))
    nodes = np.argsort(rng.random((n_eval, z_all.shape[0])), axis=1)[:, :30]
    ref = model.node_scores(z_all[nodes], u, fast=False)
    out = {}
    for name, precision, compiled in VARIANTS:
        kw = {"fast": False} if name == "reference" else {"precision": precision, "compiled": compiled}
        phi = model.node_scores(z_all[nodes], u, **kw)
        out[name] = {**ranking(model, z_all, objective, n_eval, seed, **kw),
                     "max_abs_score_diff_to_reference": float(np.abs(phi - ref).max()),
                     "score_scale": float(np.abs(ref).max()),
                     "same_argmin_as_reference_share": float(np.mean(np.argmin(phi, 1) == np.argmin(ref, 1)))}
    return out


def _train_and_rank(ds, data, objective, args, lam: float, model_config: ModelConfig | None = None):
    t = time.perf_counter()
    res = train(ds, TrainConfig(epochs=args.epochs, lambda_cycle=lam, seed=args.seed), model_config=model_config,
                time_limit=args.time_limit)
    seconds = time.perf_counter() - t
    summary = {
        "best_epoch": res.best_epoch, "epochs_run": len(res.history), "train_seconds": seconds,
        "val_sign_acc": res.best["sign_acc"], "val_edge_loss": res.best["edge"],
        "val_cycle_loss": res.best["cycle"], "val_cycle_ratio": res.best["cycle_ratio"],
        "init_cycle_loss": res.initial["cycle"], "init_cycle_ratio": res.initial["cycle_ratio"],
        "seconds_per_epoch_median": float(np.median([h["seconds"] for h in res.history])),
        "ranking": ranking(res.model, data.z, objective, args.eval, args.seed),
    }
    return res, summary


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", default=str(ROOT / ".." / "shared" / "data"))
    ap.add_argument("--threads", type=int, default=1, help="torch threads of training and scoring")
    ap.add_argument("--time-limit", type=float, default=90.0, help="seconds of training per run")
    ap.add_argument("--epochs", type=int, default=300)
    ap.add_argument("--eval", type=int, default=300, help="held-out subgraphs for (c)")
    ap.add_argument("--reps", type=int, default=30, help="interleaved rounds of (a)")
    ap.add_argument("--latency-widths", default="64,128,32")
    ap.add_argument("--latency-threads", default="1,2")
    ap.add_argument("--latency-only", action="store_true", help="run (a) only; keep the other sections of --out")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_gnn.json"))
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    out_path = Path(args.out)

    out: dict = json.loads(out_path.read_text()) if args.latency_only and out_path.is_file() else {}
    out.update({"python": platform.python_version(), "torch": torch.__version__, "threads": args.threads,
                "cpu": platform.processor() or platform.machine(), "cpu_count": os.cpu_count()})
    widths = tuple(int(v) for v in args.latency_widths.split(","))
    threads = tuple(int(v) for v in args.latency_threads.split(","))
    out["latency_100x30"] = latency(widths, threads, args.reps)
    for r in out["latency_100x30"]["runs"]:
        print(f"latency w{r['decoder_width']:<4d} threads {r['threads']} {r['variant']:<14s} median "
              f"{r['median_ms']:7.1f} ms  IQR {r['q25_ms']:6.1f}-{r['q75_ms']:6.1f}  "
              f"ratio {r['ratio_to_reference']:.2f}",
              flush=True)
    if args.latency_only:
        write_atomic(out_path, json.dumps(out, indent=1))
        return

    data = load_psig20(args.data)
    objective = psig20_objective_normalised(data.z)
    ds = build_dataset(objective, 100, 30, n_combinations=data.n, n_continuous=10, features=data.z,
                       seed=args.seed, metadata={"objective": "cvxnonsep_psig20", "x_bounds": [1.0, 10.0]})
    study = {}
    default_model = None
    for lam in (0.0, 0.003, 1.0):
        res, study[str(lam)] = _train_and_rank(ds, data, objective, args, lam)
        print(f"lambda_cycle {lam}: {study[str(lam)]}", flush=True)
        if lam == 0.003:
            default_model = res.model
            plot_history(res.history, ROOT / "benchmarks" / "results" / "bench_gnn_curves.png",
                         best_epoch=res.best_epoch, title="psig20, 100 x 30 subgraphs, lambda_cycle 0.003")
    default = study["0.003"]
    targets = {"mean_spearman": 0.80, "top1_share": 0.50}
    out["training"] = {"dataset": "psig20, 100 subgraphs x 30 nodes (3,000 samples), 80/20 split by subgraph",
                       "seconds_per_epoch_median": default["seconds_per_epoch_median"],
                       "time_limit_s": args.time_limit}
    out["psig20_ranking"] = {"targets": targets, **default["ranking"]}
    out["psig20_ranking_inference_variants"] = ranking_variants(default_model, data.z, objective, args.eval,
                                                                args.seed)
    print("inference variants", out["psig20_ranking_inference_variants"], flush=True)
    _, w32 = _train_and_rank(ds, data, objective, args, 0.003, ModelConfig(10, 10, decoder_width=32))
    out["psig20_ranking_decoder_width_32"] = {"targets": targets, "lambda_cycle": 0.003, **w32}
    print("decoder width 32", w32, flush=True)
    out["lambda_cycle_study"] = study
    out["units"] = "losses in the data set's unit: std of f about each subgraph's mean (training split)"
    write_atomic(out_path, json.dumps(out, indent=1))
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    main()
