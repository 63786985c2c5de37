"""Training of the edge-flow network (SPEC section 8).

Loss per batch of subgraphs, with D_ij = (f_i - f_j) / s the true
difference in the data set's unit s (:func:`objective_scale`) and F = f_hat:

    L = L_edge + lambda_cycle L_cycle,
    L_edge  = mean over ordered edges i != j of rho(F_ij - D_ij),  rho = Huber(delta) or squared error,
    L_cycle = mean over triangles (i, j, k) of (F_ij + F_jk + F_ki)^2.

Because F is exactly antisymmetric (see :mod:`tnmjx.recommend.model`), the
ordered-edge mean equals the mean over unordered pairs, and the mean over
ordered triples of distinct nodes equals the mean over triangles.

Protocol: the data set is split by subgraph (no context is shared between
train and validation), AdamW, mini-batches of whole subgraphs, the weights
of the epoch with the smallest validation edge loss kept (the checkpoint),
early stopping after ``patience`` epochs without improvement.  A seed fixes
the split, the initialisation, the batch order and the dropout masks.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tnmjx.errors import DesignError
from tnmjx.fileio import write_atomic
from tnmjx.recommend.checkpoint import TrainedModel, save_model
from tnmjx.recommend.dataset import SubgraphDataset
from tnmjx.recommend.model import EdgeFlowNet, ModelConfig


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """Training hyper-parameters.

    Attributes:
        epochs: most epochs.
        lr, weight_decay: AdamW.
        batch_subgraphs: subgraphs per optimizer step.
        loss: ``"huber"`` or ``"mse"`` edge loss.
        huber_delta: Huber threshold, in the data set's unit s.
        lambda_cycle: weight of the cycle loss (SPEC default 0.003; study 0, 0.003, 1).
        val_fraction: share of subgraphs held out for validation.
        patience: early stop after this many epochs without a lower validation edge loss (0: never).
        seed: split, initialisation, batch order and dropout.
        grad_clip: gradient-norm clip (0: none).
    """

    epochs: int = 300
    lr: float = 2e-3
    weight_decay: float = 1e-4
    batch_subgraphs: int = 8
    loss: str = "huber"
    huber_delta: float = 1.0
    lambda_cycle: float = 0.003
    val_fraction: float = 0.2
    patience: int = 40
    seed: int = 0
    grad_clip: float = 5.0

    def __post_init__(self):
        if self.loss not in ("huber", "mse"):
            raise DesignError("loss", f"unknown loss {self.loss!r}", "huber, mse")
        if not 0.0 < self.val_fraction < 1.0:
            raise DesignError("val_fraction", f"invalid value {self.val_fraction!r}", "(0, 1)")
        if self.lambda_cycle < 0 or self.huber_delta <= 0 or self.lr <= 0:
            raise DesignError("train config", "lambda_cycle >= 0, huber_delta > 0 and lr > 0 are required")
        for name in ("epochs", "batch_subgraphs"):
            if int(getattr(self, name)) < 1:
                raise DesignError(name, f"invalid value {getattr(self, name)!r}", ">= 1")

    def replace(self, **kw) -> TrainConfig:
        return dataclasses.replace(self, **kw)


# ---------------------------------------------------------------------------
# losses and metrics
# ---------------------------------------------------------------------------
def _edge_weights(mask: torch.Tensor) -> torch.Tensor:
    """(B, n, n) 1 on ordered edges between valid distinct nodes."""
    m = mask.to(torch.float32)
    eye = torch.eye(mask.shape[1], dtype=torch.float32)
    return m.unsqueeze(2) * m.unsqueeze(1) * (1.0 - eye)


def edge_loss(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor, loss: str = "huber",
              delta: float = 1.0) -> torch.Tensor:
    """Mean over valid ordered edges of Huber(delta) or squared error.

    Shapes: pred, target (B, n, n), mask (B, n) bool -> scalar.
    """
    w = _edge_weights(mask)
    err = pred - torch.where(w > 0, target, torch.zeros_like(target))
    per = torch.nn.functional.huber_loss(err, torch.zeros_like(err), reduction="none", delta=delta) \
        if loss == "huber" else err ** 2
    return (per * w).sum() / w.sum().clamp_min(1.0)


def cycle_loss(pred: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean over triangles (i, j, k) of valid distinct nodes of (F_ij + F_jk + F_ki)^2.

    Shapes: pred (B, n, n), mask (B, n) bool -> scalar.  Memory O(B n^3).
    """
    c = pred.unsqueeze(3) + pred.unsqueeze(1) + pred.transpose(1, 2).unsqueeze(2)  # [b,i,j,k]
    w2 = _edge_weights(mask)
    w3 = w2.unsqueeze(3) * w2.unsqueeze(1) * w2.transpose(1, 2).unsqueeze(2)
    return (c ** 2 * w3).sum() / w3.sum().clamp_min(1.0)


def cycle_ratio(pred: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Scale-free cycle inconsistency: L_cycle / mean over triangles of (F_ij^2 + F_jk^2 + F_ki^2).

    About 1 for an unstructured antisymmetric flow (independent edges), 0 for a consistent flow
    F_ij = s_i - s_j.  Unlike L_cycle it does not shrink just because the outputs are small (as they
    are at initialisation).  Shapes: pred (B, n, n), mask (B, n) bool -> scalar.
    """
    sq = pred ** 2
    c = sq.unsqueeze(3) + sq.unsqueeze(1) + sq.transpose(1, 2).unsqueeze(2)
    w2 = _edge_weights(mask)
    w3 = w2.unsqueeze(3) * w2.unsqueeze(1) * w2.transpose(1, 2).unsqueeze(2)
    den = (c * w3).sum() / w3.sum().clamp_min(1.0)
    return cycle_loss(pred, mask) / den.clamp_min(1e-30)


def sign_counts(pred, target, mask) -> tuple[int, int]:
    """(correct, total) over unordered pairs i < j of valid nodes with a nonzero true difference.

    A pair counts as correct when sign(pred_ij) == sign(target_ij) (a predicted 0 is wrong).
    Shapes: pred, target (B, n, n), mask (B, n) bool (numpy or torch).
    """
    p, t, m = (np.asarray(a.detach() if isinstance(a, torch.Tensor) else a) for a in (pred, target, mask))
    n = p.shape[-1]
    iu = np.triu(np.ones((n, n), bool), 1)
    sel = iu & m[:, :, None] & m[:, None, :] & (t != 0)
    return int(np.sum(np.sign(p[sel]) == np.sign(t[sel]))), int(np.sum(sel))


def sign_accuracy(pred, target, mask=None) -> float:
    """Share of edges whose predicted difference has the sign of the true one (see :func:`sign_counts`).

    Shapes: pred, target (B, n, n) or (n, n); mask (B, n) or (n,) bool, default all valid.
    """
    pred, target = np.asarray(pred), np.asarray(target)
    if pred.ndim == 2:
        pred, target = pred[None], target[None]
        mask = None if mask is None else np.asarray(mask)[None]
    mask = np.ones(pred.shape[:2], bool) if mask is None else np.asarray(mask, bool)
    ok, tot = sign_counts(pred, target, mask)
    return ok / tot if tot else float("nan")


# ---------------------------------------------------------------------------
# data preparation
# ---------------------------------------------------------------------------
def objective_scale(f: np.ndarray) -> float:
    """The data set's unit s: std of the objective about each subgraph's mean (valid nodes; 1 if degenerate)."""
    f = np.asarray(f, dtype=float)
    ok = np.isfinite(f)
    cnt = ok.sum(axis=1, keepdims=True)
    mean = np.where(ok, f, 0.0).sum(axis=1, keepdims=True) / np.maximum(cnt, 1)
    dev = (f - mean)[ok]
    s = float(np.sqrt(np.mean(dev ** 2))) if dev.size else 0.0
    return s if s > 0 and np.isfinite(s) else 1.0


@dataclasses.dataclass(frozen=True, eq=False)
class _Tensors:
    z: torch.Tensor  # (S, n, k) normalised features
    x: torch.Tensor  # (S, n_x)
    d: torch.Tensor  # (S, n, n) scaled true differences (0 where invalid)
    m: torch.Tensor  # (S, n) bool


def _tensors(ds: SubgraphDataset, lo: np.ndarray, hi: np.ndarray, scale: float) -> _Tensors:
    span = np.where(hi > lo, hi - lo, 1.0)
    z = (ds.features[ds.nodes] - lo) / span
    ok = np.isfinite(ds.f) & ds.done[:, None]
    f = np.where(ok, ds.f, 0.0) / scale
    d = f[:, :, None] - f[:, None, :]
    return _Tensors(torch.as_tensor(z, dtype=torch.float32), torch.as_tensor(ds.x, dtype=torch.float32),
                    torch.as_tensor(d, dtype=torch.float32), torch.as_tensor(ok))


def split_indices(n_subgraphs: int, val_fraction: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """(train, validation) subgraph indices, a seeded random split (at least one of each)."""
    if n_subgraphs < 2:
        raise DesignError("dataset", f"{n_subgraphs} subgraph(s) cannot be split", ">= 2 subgraphs")
    perm = np.random.default_rng([int(seed), 7]).permutation(n_subgraphs)
    n_val = min(max(1, int(round(val_fraction * n_subgraphs))), n_subgraphs - 1)
    return np.sort(perm[n_val:]), np.sort(perm[:n_val])


@torch.no_grad()
def _evaluate(net: EdgeFlowNet, t: _Tensors, cfg: TrainConfig, batch: int = 32) -> dict[str, float]:
    was = net.training
    net.eval()
    tot_e = tot_c = tot_r = 0.0
    ok = cnt = 0
    n = t.z.shape[0]
    for s in range(0, n, batch):
        sl = slice(s, s + batch)
        pred = net(t.z[sl], t.x[sl], t.m[sl])
        w = pred.shape[0]
        tot_e += float(edge_loss(pred, t.d[sl], t.m[sl], cfg.loss, cfg.huber_delta)) * w
        tot_c += float(cycle_loss(pred, t.m[sl])) * w
        tot_r += float(cycle_ratio(pred, t.m[sl])) * w
        a, b = sign_counts(pred, t.d[sl], t.m[sl])
        ok, cnt = ok + a, cnt + b
    net.train(was)
    acc = ok / cnt if cnt else float("nan")
    return {"edge": tot_e / n, "cycle": tot_c / n, "cycle_ratio": tot_r / n, "sign_acc": acc}


@dataclasses.dataclass(frozen=True, eq=False)
class TrainResult:
    """Outcome of :func:`train`.

    Attributes:
        model: the network at the best epoch (minimum validation edge loss), eval mode.
        history: one dict per epoch: epoch, train_edge, train_cycle, train_sign_acc,
            val_edge, val_cycle, val_cycle_ratio, val_sign_acc, seconds (losses in the data set's unit s).
        best_epoch: 1-based epoch of the checkpoint.
        best: the validation metrics at ``best_epoch``.
        initial: the validation metrics at initialisation.
        train_idx, val_idx: the split.
        checkpoint: the file written (or None).
    """

    model: TrainedModel
    history: tuple[dict[str, float], ...]
    best_epoch: int
    best: dict[str, float]
    initial: dict[str, float]
    train_idx: np.ndarray
    val_idx: np.ndarray
    checkpoint: Path | None = None


def initial_model(ds: SubgraphDataset, model_config: ModelConfig | None = None, seed: int = 0) -> EdgeFlowNet:
    """The untrained network :func:`train` starts from for this data set and seed."""
    cfg = model_config or ModelConfig(ds.features.shape[1], ds.x.shape[1])
    return EdgeFlowNet(cfg, torch.Generator().manual_seed(int(seed)))


def train(
    ds: SubgraphDataset,
    config: TrainConfig = TrainConfig(),  # noqa: B008  (frozen dataclass: immutable default)
    model_config: ModelConfig | None = None,
    *,
    out_dir: str | Path | None = None,
    time_limit: float | None = None,
    progress: bool = False,
) -> TrainResult:
    """Train an :class:`EdgeFlowNet` on a subgraph data set.

    Args:
        ds: the data set (incomplete subgraphs and NaN objectives are masked out).
        config: see :class:`TrainConfig`.
        model_config: default ``ModelConfig(k, n_x)`` from the data set's dimensions.
        out_dir: if given, writes ``best.pt`` (checkpoint), ``history.json`` and ``history.png``.
        time_limit: stop after this many seconds of training (checked per epoch).
        progress: print one line per epoch.

    Raises:
        DesignError: a model config whose dimensions differ from the data set's.
    """
    k, n_x = ds.features.shape[1], ds.x.shape[1]
    mcfg = model_config or ModelConfig(k, n_x)
    if (mcfg.n_features, mcfg.n_context) != (k, n_x):
        raise DesignError("model_config", f"dimensions ({mcfg.n_features}, {mcfg.n_context})",
                          f"the data set's ({k}, {n_x})")
    tr_idx, va_idx = split_indices(ds.n_subgraphs, config.val_fraction, config.seed)
    lo, hi = ds.features.min(axis=0), ds.features.max(axis=0)
    scale = objective_scale(np.where(ds.done[tr_idx, None], ds.f[tr_idx], np.nan))
    tr, va = _tensors(ds.subset(tr_idx), lo, hi, scale), _tensors(ds.subset(va_idx), lo, hi, scale)

    gen = torch.Generator().manual_seed(int(config.seed))
    net = EdgeFlowNet(mcfg, gen)
    opt = torch.optim.AdamW(net.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    order_rng = np.random.default_rng([int(config.seed), 11])
    initial = _evaluate(net, va, config)
    best_state = {k_: v.clone() for k_, v in net.state_dict().items()}
    best, best_epoch, since = dict(initial), 0, 0
    history: list[dict[str, float]] = []
    t0 = time.perf_counter()
    n_tr = tr.z.shape[0]
    for epoch in range(1, config.epochs + 1):
        te = time.perf_counter()
        net.train()
        perm = order_rng.permutation(n_tr)
        sums = np.zeros(2)
        ok = cnt = 0
        for s in range(0, n_tr, config.batch_subgraphs):
            b = torch.as_tensor(perm[s:s + config.batch_subgraphs])
            pred = net(tr.z[b], tr.x[b], tr.m[b], generator=gen)
            le = edge_loss(pred, tr.d[b], tr.m[b], config.loss, config.huber_delta)
            lc = cycle_loss(pred, tr.m[b])
            loss = le + config.lambda_cycle * lc if config.lambda_cycle > 0 else le
            opt.zero_grad(set_to_none=True)
            loss.backward()
            if config.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(net.parameters(), config.grad_clip)
            opt.step()
            sums += np.array([float(le.detach()), float(lc.detach())]) * len(b)
            a, c = sign_counts(pred, tr.d[b], tr.m[b])
            ok, cnt = ok + a, cnt + c
        val = _evaluate(net, va, config)
        row = {"epoch": epoch, "train_edge": sums[0] / n_tr, "train_cycle": sums[1] / n_tr,
               "train_sign_acc": ok / cnt if cnt else float("nan"), "val_edge": val["edge"],
               "val_cycle": val["cycle"], "val_cycle_ratio": val["cycle_ratio"], "val_sign_acc": val["sign_acc"],
               "seconds": time.perf_counter() - te}
        history.append(row)
        if progress:
            print(f"epoch {epoch:4d}  edge {row['train_edge']:.4f}/{val['edge']:.4f}  cycle {val['cycle']:.4g}"
                  f"  sign {val['sign_acc']:.3f}  {row['seconds']:.2f} s", flush=True)
        if val["edge"] < best["edge"] or best_epoch == 0:
            best, best_epoch, since = dict(val), epoch, 0
            best_state = {k_: v.clone() for k_, v in net.state_dict().items()}
        else:
            since += 1
        if config.patience and since >= config.patience:
            break
        if time_limit is not None and time.perf_counter() - t0 > time_limit:
            break
    net.load_state_dict(best_state)
    meta = {"dataset": dict(ds.metadata), "train_config": dataclasses.asdict(config), "best_epoch": best_epoch,
            "best": best, "n_train": int(len(tr_idx)), "n_val": int(len(va_idx))}
    model = TrainedModel(net, lo, hi, scale, _plain(meta))
    ckpt = None
    if out_dir is not None:
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        ckpt = save_model(out / "best.pt", model)
        write_atomic(out / "history.json", json.dumps(
            _plain({"history": history, "best_epoch": best_epoch, "best": best, "initial": initial}), indent=1))
        from tnmjx.recommend.plots import plot_history

        plot_history(history, out / "history.png", best_epoch=best_epoch)
    return TrainResult(model, tuple(history), best_epoch, best, initial, tr_idx, va_idx, ckpt)


def _plain(obj: Any) -> Any:
    """Nested dicts/lists of Python scalars (for JSON and weights-only checkpoints)."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_plain(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    return obj


def evaluate_model(model: TrainedModel, ds: SubgraphDataset, config: TrainConfig = TrainConfig()) -> dict[str, float]:  # noqa: B008
    """Edge loss, cycle loss (in the model's unit) and sign accuracy of ``model`` on ``ds``."""
    t = _tensors(ds, model.feature_lo, model.feature_hi, model.f_scale)
    return _evaluate(model.net, t, config)
