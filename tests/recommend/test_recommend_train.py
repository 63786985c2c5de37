"""Training on the synthetic objective: accuracy, recommendation quality, cycle loss, determinism, checkpoints, CLI."""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np
import pytest
import torch
from conftest import N_X, held_out_contexts

from tnmjx.design import catalogue
from tnmjx.errors import DesignError
from tnmjx.optimize import IntegerEncoding, MDPSOParams, Recommender, RecommenderEncoding, minimize
from tnmjx.optimize.space import Real, Space
from tnmjx.recommend import (
    TETHERNET_GROUPS,
    GNNRecommender,
    TrainConfig,
    build_dataset,
    evaluate_model,
    load_model,
    node_scorer,
    save_model,
    train,
)
from tnmjx.recommend.cli import add_commands

RAW = catalogue.feature_matrix()


def test_held_out_sign_accuracy_after_a_fixed_epoch_budget(trained, synthetic):
    """60 epochs reach 0.90 sign accuracy; their wall time (target 2 min) is benchmarks/bench_gnn_train.py's."""
    res, _ = trained
    assert res.best["sign_acc"] >= 0.90
    # on fresh contexts and random subgraphs, not seen in training or validation
    u, nodes = held_out_contexts(200, 1)
    true = np.take_along_axis(synthetic.values(u), nodes, axis=1)
    pred = res.model.edge_flow(RAW[nodes], u)
    from tnmjx.recommend import sign_accuracy

    assert sign_accuracy(pred, true[:, :, None] - true[:, None, :]) >= 0.90
    # the history is logged per epoch and the checkpoint is the minimum validation edge loss
    h = res.history
    assert {"train_edge", "train_cycle", "train_sign_acc", "val_edge", "val_cycle", "val_sign_acc"} <= set(h[0])
    assert res.best["edge"] == pytest.approx(min(r["val_edge"] for r in h))
    assert h[res.best_epoch - 1]["val_edge"] == pytest.approx(res.best["edge"])


def test_recommended_node_in_true_top3(trained, synthetic):
    res, _ = trained
    u, nodes = held_out_contexts(200, 2)
    true = np.take_along_axis(synthetic.values(u), nodes, axis=1)
    pick = np.argmin(res.model.node_scores(RAW[nodes], u), axis=1)
    rank = np.argsort(np.argsort(true, axis=1), axis=1)[np.arange(len(u)), pick]
    assert np.mean(rank < 3) >= 0.80


def test_cycle_loss_falls_with_lambda_cycle(synthetic):
    """lambda_cycle > 0 makes the learnt flow more consistent than the same network at initialisation.

    At initialisation the decoder is nearly additive in (e_i, e_j), so its flow is small and nearly
    consistent: the raw cycle loss there is ~1e-5.  The scale-free cycle ratio (cycle loss over the
    mean squared edge flow around the triangles) compares like with like; and the raw cycle loss is
    compared with the lambda_cycle = 0 run from the same seed.
    """
    ds = build_dataset(synthetic, 40, 30, n_combinations=180, n_continuous=N_X, features=RAW, seed=3)
    cfg = TrainConfig(epochs=25, patience=0, seed=0)
    with_cycle = train(ds, cfg.replace(lambda_cycle=1.0))
    without = train(ds, cfg.replace(lambda_cycle=0.0))
    assert with_cycle.best["cycle_ratio"] < with_cycle.initial["cycle_ratio"]
    assert with_cycle.best["cycle"] < 0.5 * without.best["cycle"]
    assert with_cycle.best["cycle_ratio"] < without.best["cycle_ratio"]


def test_training_is_deterministic_for_a_seed(synthetic_dataset):
    ds = synthetic_dataset.subset(np.arange(12))
    cfg = TrainConfig(epochs=3, patience=0, seed=4, batch_subgraphs=4)
    a, b = train(ds, cfg), train(ds, cfg)
    strip = lambda h: [{k: v for k, v in r.items() if k != "seconds"} for r in h]
    assert strip(a.history) == strip(b.history)
    for (k, va), vb in zip(a.model.net.state_dict().items(), b.model.net.state_dict().values(), strict=True):
        assert torch.equal(va, vb), k
    c = train(ds, cfg.replace(seed=5))
    assert strip(c.history) != strip(a.history)


def test_checkpoint_round_trip_and_bad_files(trained, synthetic_dataset, tmp_path):
    res, _ = trained
    path = save_model(tmp_path / "m.pt", res.model)
    back = load_model(path, n_features=7, n_context=N_X)
    u, nodes = held_out_contexts(4, 3)
    np.testing.assert_array_equal(back.edge_flow(RAW[nodes], u), res.model.edge_flow(RAW[nodes], u))
    assert evaluate_model(back, synthetic_dataset.subset(res.val_idx))["edge"] == pytest.approx(res.best["edge"])
    blob = torch.load(path, weights_only=True)

    def bad(name, change):
        b = dict(blob)
        change(b)
        torch.save(b, tmp_path / name)
        return tmp_path / name

    cases = {
        "missing.pt": (lambda b: b.pop("state_dict"), "missing keys"),
        "format.pt": (lambda b: b.update(format="other"), "format"),
        "version.pt": (lambda b: b.update(version=99), "version"),
        "config.pt": (lambda b: b.update(config={**b["config"], "width": 3}), "bad model config"),
        "shape.pt": (lambda b: b.update(config={**b["config"], "hidden": 32}), "shape"),
        "params.pt": (lambda b: b.update(state_dict={k: v for k, v in list(b["state_dict"].items())[1:]}),
                      "parameters do not match"),
        "bounds.pt": (lambda b: b.update(feature_lo=[0.0]), "feature bounds"),
    }
    for name, (change, msg) in cases.items():
        with pytest.raises(DesignError, match=msg):
            load_model(bad(name, change))
    (tmp_path / "junk.pt").write_bytes(b"\x00garbage")
    with pytest.raises(DesignError, match="not a readable"):
        load_model(tmp_path / "junk.pt")
    torch.save([1, 2], tmp_path / "list.pt")
    with pytest.raises(DesignError, match="not a checkpoint dict"):
        load_model(tmp_path / "list.pt")
    with pytest.raises(DesignError, match="file not found"):
        load_model(tmp_path / "none.pt")
    with pytest.raises(DesignError, match="continuous variables"):
        load_model(path, n_context=17)
    with pytest.raises(DesignError, match="features"):
        GNNRecommender(back, np.zeros((180, 5)), np.zeros(N_X), np.ones(N_X))


def test_gnn_mdpso_needs_fewer_evaluations_than_integer_mdpso(trained, synthetic):
    """GNN-aided MDPSO against the integer-coded baseline from the same initial populations, 5 seeds.

    The objective's continuous weight is raised (w = 2) for a clearer continuous optimum; objective
    differences between combinations, which is what the network learnt, do not depend on w.
    "Reached" = best objective within tol of the joint optimum, tol below half the gap between the
    best and the second-best combination's optima, so reaching it needs the best combination.
    """
    res, _ = trained
    obj = dataclasses.replace(synthetic, w=2.0)
    f_star, _, _ = obj.optimum()
    per_combo = np.array([dataclasses.replace(obj, features=obj.features[[k]]).optimum()[0] for k in range(180)])
    gap = np.sort(per_combo)[1] - np.sort(per_combo)[0]
    tol = min(0.01, 0.5 * gap)
    space = Space(tuple(Real(f"u{i}", 0.0, 1.0) for i in range(N_X)))
    fn = lambda x, c: (obj(c - 1, x), np.zeros(len(x)))
    reco = GNNRecommender(res.model, RAW, np.zeros(N_X), np.ones(N_X), n_sn=30, n_near=14, k_near=17,
                          groups=TETHERNET_GROUPS, base=1)
    assert isinstance(reco, Recommender)
    params = MDPSOParams.unconstrained(pop_size=30, max_iter=60, stall_iters=0)
    budget = params.pop_size * params.max_iter

    def evals_to_optimum(enc, seed):
        r = minimize(enc, params, seed=seed, progress=False)
        hit = [h.n_evals for h in r.history if h.best_f <= f_star + tol]
        return hit[0] if hit else budget + 1

    gnn = [evals_to_optimum(RecommenderEncoding("syn_gnn", space, 180, fn, reco, False, 1), s) for s in range(5)]
    base = [evals_to_optimum(IntegerEncoding("syn_int", space, 180, fn, False, 1), s) for s in range(5)]
    print(f"evaluations to the optimum (tol {tol:.3g}): GNN {gnn}, integer {base}")
    assert np.median(gnn) <= budget
    assert np.median(gnn) < np.median(base), (gnn, base)


def test_node_scorer_plugs_into_subgraph_recommender(trained, synthetic):
    from tnmjx.optimize import SubgraphRecommender

    res, _ = trained
    score = node_scorer(res.model, RAW, np.zeros(N_X), np.ones(N_X), base=1)
    u, nodes = held_out_contexts(3, 4)
    batched = res.model.node_scores(RAW[nodes], u)
    np.testing.assert_allclose(score(u[0], nodes[0] + 1), batched[0], rtol=1e-5, atol=1e-6)
    seen = []

    def recorded(x_q, nodes_q):
        seen.append((np.array(nodes_q), score(x_q, nodes_q)))
        return seen[-1][1]

    feats = catalogue.normalize_features(RAW)
    reco = SubgraphRecommender(recorded, feats, n_sn=8, k_near=20, base=1)
    cached = np.array([1, 90, 180])
    out = reco(u, cached, np.random.default_rng(0))
    assert out.shape == (3,) and len(seen) == 3
    for q, (nodes_q, phi) in enumerate(seen):
        # the subgraph: the cached node and 7 distinct others among its 20 nearest; the pick its best node
        assert nodes_q[0] == cached[q] and len(set(nodes_q)) == 8
        d = np.linalg.norm(feats - feats[cached[q] - 1], axis=1)
        d[cached[q] - 1] = np.inf
        assert np.all(d[nodes_q[1:] - 1] <= np.sort(d)[19])
        assert out[q] == nodes_q[np.argmin(phi)]


def test_cli_train(synthetic_dataset, tmp_path, capsys):
    from tnmjx.recommend import save_dataset

    data = save_dataset(tmp_path / "ds", synthetic_dataset.subset(np.arange(10)))
    parser = argparse.ArgumentParser()
    add_commands(parser.add_subparsers(dest="cmd"))
    args = parser.parse_args(["train", str(data), "--out", str(tmp_path / "run"), "--epochs", "2",
                              "--lambda-cycle", "0.5", "--seed", "1", "--quiet"])
    assert args.func(args) == 0
    assert (tmp_path / "run" / "best.pt").is_file() and (tmp_path / "run" / "history.png").is_file()
    m = load_model(tmp_path / "run" / "best.pt")
    assert m.metadata["train_config"]["lambda_cycle"] == 0.5
    assert "best epoch" in capsys.readouterr().out


def test_checkpoint_and_dataset_writes_are_atomic(trained, synthetic_dataset, tmp_path, failing_rename):
    """A failed write (the final rename) leaves the old checkpoint and data set whole and no stray file."""
    from tnmjx.recommend import load_dataset, save_dataset

    res, _ = trained
    ds = synthetic_dataset.subset(np.arange(6))
    pt = save_model(tmp_path / "m.pt", res.model)
    npz = save_dataset(tmp_path / "ds", ds)
    old = {p.name: p.read_bytes() for p in tmp_path.iterdir()}
    assert set(old) == {"m.pt", "ds.npz", "ds.json"}
    with failing_rename():
        with pytest.raises(OSError, match="disk gone"):
            save_model(pt, res.model)
        with pytest.raises(OSError, match="disk gone"):
            save_dataset(tmp_path / "ds", synthetic_dataset.subset(np.arange(4)))
    assert {p.name: p.read_bytes() for p in tmp_path.iterdir()} == old
    assert load_dataset(npz).f.shape == ds.f.shape
    for p in tmp_path.iterdir():
        assert p.stat().st_mode & 0o777 == 0o644, p.name
