"""Least-squares node scores, the sign-accuracy metric, antisymmetry, neighbourhoods and subgraph sampling."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from tnmjx.design import catalogue
from tnmjx.errors import DesignError
from tnmjx.recommend import (
    TETHERNET_GROUPS,
    EdgeFlowNet,
    ModelConfig,
    cycle_loss,
    least_squares_scores,
    neighbourhood,
    sample_subgraphs,
    sign_accuracy,
)


@pytest.mark.parametrize("n", [2, 3, 5, 30, 101, 180])
def test_least_squares_recovers_consistent_flow_exactly(n):
    rng = np.random.default_rng(n)
    s = rng.normal(size=(4, n)) * 10
    flow = s[:, :, None] - s[:, None, :]
    phi = least_squares_scores(flow)
    np.testing.assert_allclose(phi, s - s.mean(axis=1, keepdims=True), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(np.argmin(phi, axis=1), np.argmin(s, axis=1))
    # it is the least-squares solution: the normal equations (n I - 1 1^T) Phi = F 1 hold
    np.testing.assert_allclose(n * phi - phi.sum(axis=1, keepdims=True), flow.sum(axis=2), atol=1e-9)


def test_least_squares_uses_the_antisymmetric_part():
    rng = np.random.default_rng(0)
    s = rng.normal(size=7)
    sym = rng.normal(size=(7, 7))
    flow = s[:, None] - s[None, :] + (sym + sym.T)  # a symmetric perturbation carries no ranking information
    np.testing.assert_allclose(least_squares_scores(flow), s - s.mean(), atol=1e-12)
    with pytest.raises(DesignError, match=r"^flow: wrong shape \(3, 4\)"):
        least_squares_scores(np.zeros((3, 4)))


def test_sign_accuracy_hand_computed():
    # true f = (0, 1, 3, 3): pairs (0,1) -1, (0,2) -3, (0,3) -3, (1,2) -2, (1,3) -2, (2,3) 0 (tie, not counted)
    f = np.array([0.0, 1.0, 3.0, 3.0])
    true = f[:, None] - f[None, :]
    pred = np.array([
        [0.0, -0.5, 2.0, -1.0],   # (0,1) right, (0,2) wrong, (0,3) right
        [0.5, 0.0, 0.0, -4.0],    # (1,2) predicted 0: wrong, (1,3) right
        [-2.0, 0.0, 0.0, 7.0],    # (2,3) tie: ignored
        [1.0, 4.0, -7.0, 0.0],
    ])
    assert sign_accuracy(pred, true) == pytest.approx(3 / 5)
    # masking node 2 leaves pairs (0,1), (0,3), (1,3): all right
    assert sign_accuracy(pred, true, np.array([True, True, False, True])) == pytest.approx(1.0)


def test_model_is_exactly_antisymmetric_and_masks():
    cfg = ModelConfig(7, 5)
    net = EdgeFlowNet(cfg, torch.Generator().manual_seed(0))
    z, x = torch.rand(3, 9, 7), torch.rand(3, 5)
    mask = torch.ones(3, 9, dtype=torch.bool)
    mask[1, 4:] = False
    net.train()  # dropout active: antisymmetry still exact
    f = net(z, x, mask, generator=torch.Generator().manual_seed(1))
    torch.testing.assert_close(f, -f.transpose(1, 2), rtol=0, atol=0)
    assert torch.all(f[1, 4:] == 0) and torch.all(f[1, :, 4:] == 0)
    # a consistent flow has zero cycle loss; the network's is finite and nonnegative
    s = torch.randn(2, 6)
    assert float(cycle_loss(s[:, :, None] - s[:, None, :], torch.ones(2, 6, dtype=torch.bool))) < 1e-10
    assert float(cycle_loss(f.detach(), mask)) >= 0
    net.eval()
    # masked nodes do not influence the others
    z2 = z.clone()
    z2[1, 4:] = 9.0
    torch.testing.assert_close(net(z, x, mask)[1, :4, :4], net(z2, x, mask)[1, :4, :4])
    with pytest.raises(DesignError, match=r"^z: wrong shape \(2, 4, 6\)"):
        net(torch.rand(2, 4, 6), torch.rand(2, 5))


def test_tethernet_neighbourhood_is_one_attribute_changes():
    feats = catalogue.feature_matrix()
    nb = neighbourhood(feats, 17, TETHERNET_GROUPS)
    combos = catalogue.combinations()
    for c in (0, 57, 179):
        a = combos[c]
        for j in nb[c]:
            b = combos[j]
            changed = (a.thruster != b.thruster) + (a.material != b.material) + (a.shape != b.shape)
            assert changed == 1
    # beyond 17 the list continues with two-attribute changes, nearest first
    assert neighbourhood(feats, 30, TETHERNET_GROUPS)[0, :17].tolist() == nb[0].tolist()


def test_sample_subgraphs_distinct_and_include_cached():
    feats = catalogue.feature_matrix()
    nb = neighbourhood(feats, 17, TETHERNET_GROUPS)
    rng = np.random.default_rng(0)
    cached = rng.integers(0, 180, 100)
    sub = sample_subgraphs(cached, nb, 180, 30, 14, rng)
    assert sub.shape == (100, 30)
    np.testing.assert_array_equal(sub[:, 0], cached)
    assert all(len(set(row)) == 30 for row in sub)
    for row in sub[:10]:
        assert set(row[1:15]) <= set(nb[row[0]])
    with pytest.raises(DesignError, match="^n_sn: subgraph of 30 with 18 near nodes"):
        sample_subgraphs(cached, nb, 180, 30, 18, rng)


def test_tethernet_recommender_batched_over_particles():
    from tnmjx.design import variables
    from tnmjx.optimize import Recommender
    from tnmjx.recommend import TrainedModel, tethernet_recommender

    feats = catalogue.feature_matrix()
    net = EdgeFlowNet(ModelConfig(7, 17), torch.Generator().manual_seed(0))
    reco = tethernet_recommender(TrainedModel(net, feats.min(axis=0), feats.max(axis=0), 1.0))
    assert isinstance(reco, Recommender)
    rng = np.random.default_rng(0)
    x = variables.denormalize(rng.random((100, 17)))
    cached = rng.integers(1, 181, 100)
    out = reco(x, cached, np.random.default_rng(1))
    assert out.shape == (100,) and np.all((out >= 1) & (out <= 180))
    # the pick is the argmin of the least-squares scores on the sampled subgraph, here by the definition:
    # features and contexts scaled by hand, the full forward pass, least squares in float64
    from tnmjx.recommend import least_squares_scores

    nodes = reco.subgraphs(cached, np.random.default_rng(1))
    assert np.all(nodes[:, 0] == cached - 1)
    lo, span = feats.min(axis=0), feats.max(axis=0) - feats.min(axis=0)
    z = torch.as_tensor((feats[nodes] - lo) / np.where(span > 0, span, 1.0), dtype=torch.float32)
    u = torch.as_tensor((x - variables.LOWER) / (variables.UPPER - variables.LOWER), dtype=torch.float32)
    with torch.inference_mode():
        phi = least_squares_scores(net.eval()(z, u).double().numpy())
    np.testing.assert_array_equal(out, nodes[np.arange(100), np.argmin(phi, axis=1)] + 1)
    with pytest.raises(DesignError, match="^cached: unknown combination index"):
        reco(x, np.full(100, 181), rng)
