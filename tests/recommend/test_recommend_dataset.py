"""The subgraph data-set builder: plan, open format, resume, metadata checks and the Design adapter."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tnmjx.design import Design, catalogue, variables
from tnmjx.errors import DesignError
from tnmjx.optimize import AnalyticEvaluator
from tnmjx.recommend import build_dataset, design_objective, load_dataset


class Counting:
    """A cheap objective that records its calls and can fail after some of them."""

    def __init__(self, fail_after: int | None = None):
        self.calls, self.fail_after = [], fail_after

    def __call__(self, nodes, u):
        if self.fail_after is not None and len(self.calls) >= self.fail_after:
            raise KeyboardInterrupt("interrupted")
        self.calls.append(len(nodes))
        return nodes * 0.1 + u.sum(axis=1)


FEATS = np.arange(40, dtype=float).reshape(20, 2)
KW = dict(n_combinations=20, n_continuous=3, features=FEATS, seed=5, chunk=2)


def test_plan_and_open_format(tmp_path):
    obj = Counting()
    ds = build_dataset(obj, 7, 6, path=tmp_path / "d", metadata={"scenario": "reference", "beta": 1.5}, **KW)
    assert obj.calls == [12, 12, 12, 6]  # chunks of 2 subgraphs x 6 nodes
    assert ds.complete and ds.nodes.shape == (7, 6)
    assert all(len(set(r)) == 6 for r in ds.nodes)
    np.testing.assert_allclose(ds.f, ds.nodes * 0.1 + ds.x.sum(axis=1, keepdims=True))
    meta = json.loads((tmp_path / "d.json").read_text())
    assert meta["seed"] == 5 and meta["beta"] == 1.5 and meta["scenario"] == "reference"
    with np.load(tmp_path / "d.npz", allow_pickle=False) as z:
        assert set(z.files) == {"nodes", "x", "f", "v", "done", "features"}
    back = load_dataset(tmp_path / "d.npz")
    np.testing.assert_array_equal(back.f, ds.f)
    # the same seed draws the same plan
    again = build_dataset(Counting(), 7, 6, **KW)
    np.testing.assert_array_equal(again.nodes, ds.nodes)


def test_resume_evaluates_only_missing_subgraphs(tmp_path):
    full = build_dataset(Counting(), 9, 5, **KW)
    with pytest.raises(KeyboardInterrupt):
        build_dataset(Counting(fail_after=2), 9, 5, path=tmp_path / "r", **KW)
    part = load_dataset(tmp_path / "r")
    assert part.done.sum() == 4 and not part.complete
    obj = Counting()
    ds = build_dataset(obj, 9, 5, path=tmp_path / "r", **KW)
    assert sum(obj.calls) == 5 * 5  # the 5 missing subgraphs only
    np.testing.assert_array_equal(ds.f, full.f)
    obj = Counting()
    build_dataset(obj, 9, 5, path=tmp_path / "r", **KW)
    assert obj.calls == []  # complete: nothing to do


def test_mismatched_or_malformed_files_raise(tmp_path):
    build_dataset(Counting(), 4, 5, path=tmp_path / "m", metadata={"fidelity": "low"}, **KW)
    with pytest.raises(DesignError, match="other metadata.*fidelity"):
        build_dataset(Counting(), 4, 5, path=tmp_path / "m", metadata={"fidelity": "high"}, **KW)
    with pytest.raises(DesignError, match="other metadata"):
        build_dataset(Counting(), 4, 5, path=tmp_path / "m", metadata={"fidelity": "low"}, **{**KW, "seed": 6})
    (tmp_path / "bad.npz").write_bytes(b"not a zip")
    (tmp_path / "bad.json").write_text(json.dumps({"format": "tnmjx.recommend/subgraphs"}))
    with pytest.raises(DesignError, match="cannot read"):
        load_dataset(tmp_path / "bad")
    with pytest.raises(DesignError, match="missing"):
        load_dataset(tmp_path / "nothing")
    with pytest.raises(DesignError, match="^n_nodes: 25 nodes from 20"):
        build_dataset(Counting(), 4, 25, **KW)  # more nodes than combinations
    with pytest.raises(DesignError, match="returned shapes"):
        build_dataset(lambda n, u: np.zeros(3), 2, 5, **KW)


def test_design_adapter_builds_designs_from_normalised_context():
    ev = AnalyticEvaluator()
    seen = []

    def evaluator(designs):
        seen.extend(designs)
        return ev(designs)

    obj = design_objective(evaluator)
    feats = catalogue.feature_matrix()
    ds = build_dataset(obj, 3, 4, n_combinations=180, n_continuous=17, features=feats, seed=0)
    assert all(isinstance(d, Design) for d in seen) and len(seen) == 12
    d0 = seen[0]
    assert d0.combination == ds.nodes[0, 0] + 1
    np.testing.assert_allclose(d0.vector, variables.denormalize(ds.x[0]))
    f, v = ev([Design(tuple(variables.denormalize(ds.x[1])), int(ds.nodes[1, 2]) + 1)])
    assert ds.f[1, 2] == pytest.approx(f[0]) and ds.v[1, 2] == pytest.approx(v[0])
