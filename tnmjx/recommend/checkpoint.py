"""A trained edge-flow model with its normalisation, and its checkpoint files.

A checkpoint is a ``torch.save`` of a plain dict (tensors, numbers, strings,
lists) so that it loads with ``torch.load(weights_only=True)``: no pickled
code is ever executed.  :func:`load_model` validates the format tag, the
keys, the config and every parameter shape before it builds the model, and
raises :class:`~tnmjx.errors.DesignError` naming what is wrong.
"""

from __future__ import annotations

import dataclasses
import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from tnmjx.errors import DesignError
from tnmjx.fileio import write_atomic
from tnmjx.recommend.model import EdgeFlowNet, ModelConfig

FORMAT = "tnmjx.recommend/edgeflow"
VERSION = 1
_PAIRS_PER_CHUNK = 8192
_KEYS = ("format", "version", "config", "state_dict", "feature_lo", "feature_hi", "f_scale", "metadata")


@dataclasses.dataclass(frozen=True, eq=False)
class TrainedModel:
    """An :class:`EdgeFlowNet` in eval mode with the normalisation it was trained with.

    Attributes:
        net: the network (eval mode; not trained further through this object).
        feature_lo, feature_hi: (k,) min-max bounds of the raw node features.
        f_scale: objective unit of the network's output (f_hat_phys = f_scale * f_hat_net).
        metadata: JSON-like dict (data set metadata, training config, best epoch, ...).
    """

    net: EdgeFlowNet
    feature_lo: np.ndarray
    feature_hi: np.ndarray
    f_scale: float
    metadata: Mapping[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self):
        self.net.eval()

    @property
    def config(self) -> ModelConfig:
        return self.net.config

    def normalize_features(self, z: np.ndarray) -> np.ndarray:
        """Raw features (..., k) -> the network's inputs (constant features map to 0)."""
        span = np.where(self.feature_hi > self.feature_lo, self.feature_hi - self.feature_lo, 1.0)
        return (np.asarray(z, dtype=float) - self.feature_lo) / span

    def _inputs(self, z: np.ndarray, u: np.ndarray, normalized: bool) -> tuple[torch.Tensor, torch.Tensor]:
        zn = torch.as_tensor(np.asarray(z, dtype=float) if normalized else self.normalize_features(z),
                             dtype=torch.float32)
        return zn, torch.as_tensor(np.asarray(u, dtype=float), dtype=torch.float32)

    def edge_flow(self, z: np.ndarray, u: np.ndarray, *, normalized: bool = False) -> np.ndarray:
        """Predicted differences f_hat(i, j; X) in objective units (the network's ``forward``).

        Shapes: z (B, n, k) raw features (or normalised with ``normalized=True``),
        u (B, n_x) normalised contexts -> (B, n, n), antisymmetric.
        """
        zn, ut = self._inputs(z, u, normalized)
        b, n = zn.shape[0], zn.shape[1]
        # the pair decoder's activations are (B, n, n, width): chunks of ~8k pairs stay in cache (3x faster on CPU)
        step = max(1, _PAIRS_PER_CHUNK // max(1, n * n))
        with torch.inference_mode():
            out = torch.cat([self.net(zn[s:s + step], ut[s:s + step]) for s in range(0, b, step)]) if b else \
                torch.zeros(0, n, n)
        return out.numpy().astype(float) * self.f_scale

    def node_scores(self, z: np.ndarray, u: np.ndarray, *, normalized: bool = False, fast: bool = True,
                    precision: str = "float32", compiled: bool = False) -> np.ndarray:
        """Least-squares node scores Phi (B, n) (lower is better); see :func:`~tnmjx.recommend.least_squares_scores`.

        Args:
            z: (B, n, k) raw features (normalised with ``normalized=True``).
            u: (B, n_x) normalised contexts.
            fast: use :meth:`EdgeFlowNet.node_potentials <tnmjx.recommend.model.EdgeFlowNet.node_potentials>`
                (the same scores to float32 rounding with ``precision="float32"``, several times
                faster); ``False``: the reference, :func:`least_squares_scores` of :meth:`edge_flow`.
                The network in training mode always takes the reference.
            precision, compiled: options of the fast path (``"bfloat16"`` GEMMs, ``torch.compile``).

        Returns:
            (B, n) float64 scores in objective units, zero mean per row.
        """
        if fast and not self.net.training:
            zn, ut = self._inputs(z, u, normalized)
            phi = self.net.node_potentials(zn, ut, precision=precision, compiled=compiled)
            return phi.numpy().astype(float) * self.f_scale
        from tnmjx.recommend.recommender import least_squares_scores

        return least_squares_scores(self.edge_flow(z, u, normalized=normalized))


def save_model(path: str | Path, model: TrainedModel) -> Path:
    """Write ``model`` to ``path`` atomically (a dict loadable with ``weights_only=True``)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    blob = {
        "format": FORMAT,
        "version": VERSION,
        "config": model.config.to_dict(),
        "state_dict": {k: v.detach().clone() for k, v in model.net.state_dict().items()},
        "feature_lo": [float(v) for v in model.feature_lo],
        "feature_hi": [float(v) for v in model.feature_hi],
        "f_scale": float(model.f_scale),
        "metadata": dict(model.metadata),
    }
    buf = io.BytesIO()
    torch.save(blob, buf)
    return write_atomic(path, buf.getvalue())


def _fail(path, message: str) -> DesignError:
    return DesignError("checkpoint", f"{path}: {message}")


def load_model(
    path: str | Path, *, n_features: int | None = None, n_context: int | None = None
) -> TrainedModel:
    """Load a checkpoint written by :func:`save_model` (``torch.load(weights_only=True)``).

    Args:
        path: the file.
        n_features, n_context: if given, the dimensions the caller's problem has; a
            checkpoint trained for other dimensions is refused.

    Raises:
        DesignError: missing, unreadable or malformed file, unknown format or version,
            bad config, parameter names or shapes that do not fit the config, or
            dimensions other than ``n_features`` / ``n_context``.
    """
    path = Path(path)
    if not path.is_file():
        raise _fail(path, "file not found")
    try:
        blob = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises several types for corrupt or unsafe files
        raise _fail(path, f"not a readable weights-only torch file ({type(exc).__name__}: {exc})") from None
    if not isinstance(blob, dict):
        raise _fail(path, f"holds a {type(blob).__name__}, not a checkpoint dict")
    missing = [k for k in _KEYS if k not in blob]
    if missing:
        raise _fail(path, f"missing keys {missing}")
    if blob["format"] != FORMAT:
        raise _fail(path, f"format {blob['format']!r}, expected {FORMAT!r}")
    if blob["version"] != VERSION:
        raise _fail(path, f"version {blob['version']!r}, this tnmjx reads {VERSION}")
    if not isinstance(blob["config"], dict):
        raise _fail(path, "config is not a dict")
    try:
        config = ModelConfig.from_dict(blob["config"])
    except (DesignError, TypeError) as exc:
        raise _fail(path, f"bad model config ({exc})") from None
    lo = np.asarray(blob["feature_lo"], dtype=float)
    hi = np.asarray(blob["feature_hi"], dtype=float)
    if lo.shape != (config.n_features,) or hi.shape != (config.n_features,):
        raise _fail(path, f"feature bounds of shapes {lo.shape}, {hi.shape} for {config.n_features} features")
    f_scale = float(blob["f_scale"])
    if not np.isfinite(f_scale) or f_scale <= 0:
        raise _fail(path, f"invalid f_scale {f_scale!r}")
    if n_features is not None and config.n_features != n_features:
        raise _fail(path, f"trained for {config.n_features} node features, the problem has {n_features}")
    if n_context is not None and config.n_context != n_context:
        raise _fail(path, f"trained for {config.n_context} continuous variables, the problem has {n_context}")
    net = EdgeFlowNet(config)
    state = blob["state_dict"]
    if not isinstance(state, dict):
        raise _fail(path, "state_dict is not a dict")
    want = net.state_dict()
    if set(state) != set(want):
        extra, lack = sorted(set(state) - set(want)), sorted(set(want) - set(state))
        raise _fail(path, f"parameters do not match the config (unexpected {extra[:3]}, missing {lack[:3]})")
    for k, v in want.items():
        if not isinstance(state[k], torch.Tensor) or tuple(state[k].shape) != tuple(v.shape):
            got = tuple(state[k].shape) if isinstance(state[k], torch.Tensor) else type(state[k]).__name__
            raise _fail(path, f"parameter {k} has shape {got}, the config needs {tuple(v.shape)}")
    net.load_state_dict(state)
    meta = blob["metadata"] if isinstance(blob["metadata"], dict) else {}
    return TrainedModel(net, lo, hi, f_scale, meta)
