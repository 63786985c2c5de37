"""GNN-NavCo training time on the recommender tests' synthetic data set, against the 2-minute target.

The test ``tests/recommend/test_recommend_train.py`` checks what the
training reaches with a fixed budget of epochs (held-out sign accuracy
>= 0.90 on fresh contexts); this script times that same training, so the
time target is measured here and not in a unit test:

  - data set: :func:`tnmjx.recommend.synthetic_objective` over the 180
    tether-net combinations with 6 context variables (seed 0), 100 subgraphs
    x 30 nodes = 3,000 samples (seed 1), as the tests' fixtures build it;
  - training: ``TrainConfig(epochs=60, patience=0, seed=0)`` on one torch
    thread (the tests' setting);
  - per repetition: wall time of :func:`tnmjx.recommend.train` and the
    held-out sign accuracy on 200 fresh contexts with random 30-node subgraphs.

Median and range over ``--reps`` repetitions, the 1-minute load average
before and after as the guard against a busy machine.

Usage::

    python benchmarks/bench_gnn_train.py [--reps 3] [--out benchmarks/results/bench_gnn_train.json]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from pathlib import Path

import numpy as np
import torch
from _common import load_average, write_result

from tnmjx.design import catalogue
from tnmjx.recommend import TrainConfig, build_dataset, sign_accuracy, synthetic_objective, train

ROOT = Path(__file__).resolve().parents[1]
TARGET_S = 120.0
N_X = 6
EPOCHS = 60


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--reps", type=int, default=3)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "bench_gnn_train.json"))
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    raw = catalogue.feature_matrix()
    synthetic = synthetic_objective(catalogue.normalize_features(raw), N_X, seed=0)
    ds = build_dataset(synthetic, 100, 30, n_combinations=180, n_continuous=N_X, features=raw, seed=1,
                       metadata={"objective": "synthetic"})
    rng = np.random.default_rng([1, 99])  # the tests' held-out contexts
    u, nodes = rng.random((200, N_X)), np.argsort(rng.random((200, 180)), axis=1)[:, :30]
    true = np.take_along_axis(synthetic.values(u), nodes, axis=1)
    load_before = load_average()
    runs = []
    for rep in range(args.reps):
        t0 = time.perf_counter()
        res = train(ds, TrainConfig(epochs=EPOCHS, patience=0, seed=0))
        wall = time.perf_counter() - t0
        acc = float(sign_accuracy(res.model.edge_flow(raw[nodes], u), true[:, :, None] - true[:, None, :]))
        runs.append({"wall_s": wall, "held_out_sign_accuracy": acc, "val_sign_accuracy": float(res.best["sign_acc"]),
                     "best_epoch": int(res.best_epoch)})
        print(f"rep {rep}: {wall:6.1f} s, held-out sign accuracy {acc:.3f}", flush=True)
    walls = np.array([r["wall_s"] for r in runs])
    out = {"python": platform.python_version(), "torch": torch.__version__, "cpu_count": os.cpu_count(),
           "threads": args.threads, "epochs": EPOCHS, "samples": 3000, "target_s": TARGET_S,
           "accuracy_target": 0.90, "runs": runs, "median_wall_s": float(np.median(walls)),
           "min_wall_s": float(walls.min()), "max_wall_s": float(walls.max()),
           "meets_target": bool(np.median(walls) <= TARGET_S
                                and min(r["held_out_sign_accuracy"] for r in runs) >= 0.90),
           "load_average_1min": {"before": load_before, "after": load_average()}}
    print(f"median {out['median_wall_s']:.1f} s (target {TARGET_S:.0f} s)")
    write_result(args.out, out)


if __name__ == "__main__":
    main()
