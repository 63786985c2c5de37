"""The inference fast path (EdgeFlowNet.node_potentials) against the reference forward pass."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
import torch

from tnmjx.design import catalogue, variables
from tnmjx.errors import DesignError
from tnmjx.recommend import EdgeFlowNet, GNNRecommender, ModelConfig, TrainedModel, least_squares_scores
from tnmjx.recommend.model import PAIRS_PER_CHUNK


def _random_net(cfg: ModelConfig, seed: int) -> EdgeFlowNet:
    """A network with every parameter perturbed (LayerNorm gains and offsets, all biases included)."""
    net = EdgeFlowNet(cfg, torch.Generator().manual_seed(seed))
    g = torch.Generator().manual_seed(seed + 1000)
    with torch.no_grad():
        for p in net.parameters():
            p.add_(0.3 * torch.randn(p.shape, generator=g))
    return net.eval()


def _reference(net: EdgeFlowNet, z: torch.Tensor, x: torch.Tensor) -> np.ndarray:
    """Phi by the definition: least squares on the full forward pass's flow, in float64."""
    with torch.inference_mode():
        return least_squares_scores(net(z, x).double().numpy())


@pytest.mark.parametrize(("n", "b", "width", "pairs"), [
    (1, 3, 64, None), (2, 5, 64, None), (7, 11, 32, 100), (30, 13, 64, None), (30, 9, 128, 2000), (30, 4, 64, 1),
])
def test_fast_path_equals_reference_forward(n, b, width, pairs):
    cfg = ModelConfig(7, 17, decoder_width=width)
    net = _random_net(cfg, seed=n + width)
    g = torch.Generator().manual_seed(n)
    z, x = torch.rand(b, n, 7, generator=g), torch.rand(b, 17, generator=g)
    ref = _reference(net, z, x)
    fast = net.node_potentials(z, x, pairs_per_chunk=pairs).double().numpy()
    assert fast.shape == (b, n) and fast.dtype == np.float64
    scale = max(1.0, float(np.abs(ref).max()))
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(fast.sum(axis=1), 0.0, atol=1e-5 * scale * n)  # zero mean, as least squares
    if n > 1:
        np.testing.assert_array_equal(np.argmin(fast, axis=1), np.argmin(ref, axis=1))


def test_fast_path_chunks_do_not_change_the_result():
    net = _random_net(ModelConfig(7, 17), seed=3)
    g = torch.Generator().manual_seed(3)
    z, x = torch.rand(23, 30, 7, generator=g), torch.rand(23, 17, generator=g)
    whole = net.node_potentials(z, x, pairs_per_chunk=10**9)
    for pairs in (900, 2700, PAIRS_PER_CHUNK):
        torch.testing.assert_close(net.node_potentials(z, x, pairs_per_chunk=pairs), whole, rtol=0, atol=1e-6)
    assert net.node_potentials(z[:0], x[:0]).shape == (0, 30)


def test_trained_model_node_scores_fast_and_reference_agree():
    feats = catalogue.feature_matrix()
    net = _random_net(ModelConfig(7, 17), seed=5)
    model = TrainedModel(net, feats.min(axis=0), feats.max(axis=0), 2.5)
    rng = np.random.default_rng(0)
    nodes = np.argsort(rng.random((37, 180)), axis=1)[:, :30]
    u = rng.random((37, 17))
    ref = model.node_scores(feats[nodes], u, fast=False)
    fast = model.node_scores(feats[nodes], u)
    np.testing.assert_allclose(fast, ref, rtol=0, atol=1e-5 * max(1.0, np.abs(ref).max()))
    # bfloat16 GEMMs: close, and the ranking nearly unchanged
    low = model.node_scores(feats[nodes], u, precision="bfloat16")
    assert np.abs(low - ref).max() < 2e-2 * np.abs(ref).max()
    assert np.mean(np.argmin(low, axis=1) == np.argmin(ref, axis=1)) >= 0.9
    with pytest.raises(DesignError, match="^precision: unknown precision 'float16'"):
        model.node_scores(feats[nodes], u, precision="float16")


def test_fast_path_refuses_training_mode_and_bad_shapes():
    net = _random_net(ModelConfig(7, 17), seed=0)
    z, x = torch.rand(2, 5, 7), torch.rand(2, 17)
    net.train()
    with pytest.raises(DesignError, match="^node_potentials: called in training mode"):
        net.node_potentials(z, x)
    net.eval()
    with pytest.raises(DesignError, match=r"^z: wrong shape \(2, 5, 6\)"):
        net.node_potentials(torch.rand(2, 5, 6), x)
    with pytest.raises(DesignError, match=r"^x: wrong shape \(3, 17\)"):
        net.node_potentials(z, torch.rand(3, 17))


def test_recommender_picks_the_reference_argmin():
    feats = catalogue.feature_matrix()
    model = TrainedModel(_random_net(ModelConfig(7, 17), seed=7), feats.min(axis=0), feats.max(axis=0), 1.0)
    from tnmjx.recommend import TETHERNET_GROUPS

    reco = GNNRecommender(model, feats, variables.LOWER, variables.UPPER, 30, 14, 17, TETHERNET_GROUPS, 1)
    rng = np.random.default_rng(0)
    x = variables.denormalize(rng.random((100, 17)))
    cached = rng.integers(1, 181, 100)
    out = reco(x, cached, np.random.default_rng(1))
    nodes = reco.subgraphs(cached, np.random.default_rng(1))
    phi = model.node_scores(reco.z_norm[nodes], reco.context(x), normalized=True, fast=False)
    np.testing.assert_array_equal(out, nodes[np.arange(100), np.argmin(phi, axis=1)] + 1)
    with pytest.raises(DesignError, match="^precision: unknown precision 'half'"):
        GNNRecommender(model, feats, variables.LOWER, variables.UPPER, precision="half")


#: bfloat16's unit roundoff (8 significant bits, round to nearest even).
_BF16_U = 2.0**-8


def test_compiled_path_equals_eager():
    net = _random_net(ModelConfig(7, 17, decoder_width=32), seed=11)
    g = torch.Generator().manual_seed(11)
    # chunks of 2 subgraphs: two compiled, one eager tail
    z, x = torch.rand(5, 6, 7, generator=g), torch.rand(5, 17, generator=g)
    ref = _reference(net, z, x)
    scale = max(1.0, float(np.abs(ref).max()))
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a failed compilation falls back with a warning
        runs = {(p, c): net.node_potentials(z, x, precision=p, compiled=c, pairs_per_chunk=72).double().numpy()
                for p in ("float32", "bfloat16") for c in (False, True)}
    # float32: the compiled graph is the same arithmetic
    np.testing.assert_allclose(runs["float32", True], ref, rtol=0, atol=1e-5 * scale)
    np.testing.assert_allclose(runs["float32", True], runs["float32", False], rtol=0, atol=1e-5 * scale)
    # bfloat16: each path rounds the GEMM operands (inductor may keep a fused intermediate in float32,
    # eager does not), so compiled and eager differ by rounding, not by arithmetic.  The perturbed
    # network cancels strongly in sum_j d_ij - sum_j d_ji: both paths are off the float64 reference
    # by about 3u of its largest score (0.6 % to 2 % over 20 input draws), and the compiled path is
    # never more than 1.3x the eager path's error.  Bound: 8u, and 1.5x eager.
    err = {c: np.abs(runs["bfloat16", c] - ref).max() for c in (False, True)}
    assert err[False] <= 8 * _BF16_U * scale, err
    assert err[True] <= 8 * _BF16_U * scale, err
    assert err[True] <= 1.5 * err[False] + 1e-5 * scale, err
