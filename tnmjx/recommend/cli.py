"""``tnmjx train``: train the edge-flow recommender on a subgraph data set.

Registered by the main CLI through :func:`add_commands`.
"""

from __future__ import annotations

import argparse


def _cmd_train(args) -> int:
    import torch

    from tnmjx.recommend.dataset import load_dataset
    from tnmjx.recommend.model import ModelConfig
    from tnmjx.recommend.train import TrainConfig, train

    if args.threads:
        torch.set_num_threads(args.threads)
    ds = load_dataset(args.dataset)
    cfg = TrainConfig(epochs=args.epochs, lr=args.lr, weight_decay=args.weight_decay, batch_subgraphs=args.batch,
                      loss=args.loss, huber_delta=args.huber_delta, lambda_cycle=args.lambda_cycle,
                      val_fraction=args.val_fraction, patience=args.patience, seed=args.seed)
    mcfg = ModelConfig(ds.features.shape[1], ds.x.shape[1], decoder_width=args.decoder_width, dropout=args.dropout)
    res = train(ds, cfg, mcfg, out_dir=args.out, progress=not args.quiet)
    b = res.best
    print(f"best epoch {res.best_epoch} of {len(res.history)}: validation edge loss {b['edge']:.5g}, "
          f"cycle loss {b['cycle']:.5g}, sign accuracy {b['sign_acc']:.4f}")
    print(f"checkpoint {res.checkpoint}")
    return 0


def add_commands(subparsers) -> None:
    """Register ``train`` on the main parser's subparsers."""
    p = subparsers.add_parser("train", help="train the GNN-NavCo edge-flow recommender on a subgraph data set",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("dataset", help="data set (.npz with its .json) from build_dataset")
    p.add_argument("--out", default="runs/gnn", help="output folder: best.pt, history.json, history.png")
    p.add_argument("--lambda-cycle", type=float, default=0.003, help="weight of the cycle loss")
    p.add_argument("--epochs", type=int, default=300)
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--loss", choices=("huber", "mse"), default="huber")
    p.add_argument("--huber-delta", type=float, default=1.0, help="Huber threshold in the data set's unit")
    p.add_argument("--lr", type=float, default=2e-3)
    p.add_argument("--weight-decay", type=float, default=1e-4)
    p.add_argument("--batch", type=int, default=8, help="subgraphs per step")
    p.add_argument("--val-fraction", type=float, default=0.2)
    p.add_argument("--patience", type=int, default=40, help="early-stopping patience in epochs (0: off)")
    p.add_argument("--decoder-width", type=int, default=64)
    p.add_argument("--dropout", type=float, default=0.3)
    p.add_argument("--threads", type=int, default=0, help="torch CPU threads (0: torch's default)")
    p.add_argument("--quiet", action="store_true", help="no per-epoch lines")
    p.set_defaults(func=_cmd_train)
