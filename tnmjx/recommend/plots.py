"""Training-curve plots."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tnmjx.fileio import savefig_atomic


def plot_history(history: Sequence[dict], path: str | Path, *, best_epoch: int | None = None,
                 title: str | None = None) -> Path:
    """Edge loss, cycle loss and sign accuracy per epoch (train and validation) in one PNG.

    Args:
        history: :attr:`tnmjx.recommend.TrainResult.history`.
        path: the PNG written.
        best_epoch: marked with a vertical line (the checkpoint).
        title: figure title.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    ep = [h["epoch"] for h in history]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.4), constrained_layout=True)
    panels = (("edge", "edge loss", True), ("cycle", "cycle loss", True), ("sign_acc", "sign accuracy", False))
    for ax, (key, label, log) in zip(axes, panels, strict=True):
        ax.plot(ep, [h[f"train_{key}"] for h in history], label="train")
        ax.plot(ep, [h[f"val_{key}"] for h in history], label="validation")
        if best_epoch:
            ax.axvline(best_epoch, color="k", lw=0.8, ls="--", label="checkpoint")
        if log:
            ax.set_yscale("log")
        ax.set_xlabel("epoch")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[2].legend(loc="lower right")
    if title:
        fig.suptitle(title)
    path = Path(path)
    savefig_atomic(fig, path, dpi=90)
    plt.close(fig)
    return path
