"""The studies at smoke scale through their real entry points: reports, figures, renders, budgets, resume."""

from __future__ import annotations

import itertools
import json
import math
from dataclasses import replace as dataclasses_replace
from pathlib import Path

import numpy as np
import pytest

import studies
from studies.common import SCALES, Budget, Workspace, fmt, read_json
from tnmjx.cli import main as tnmjx_main
from tnmjx.errors import DesignError
from tnmjx.evaluate import Store
from tnmjx.optimize import load_checkpoint


class StopAfter(Budget):
    """A budget that is spent after ``n`` questions (deterministic, unlike a wall clock)."""

    def __init__(self, n: int):
        super().__init__()
        self.n = n

    def __call__(self) -> bool:
        self.n -= 1
        return self.n < 0


def _ws(tmp: Path) -> Workspace:
    return Workspace(SCALES["smoke"], tmp / "results", tmp / "renders", progress=False)


def _ready_to_compare(src: Path, tmp: Path) -> Workspace:
    """A workspace with the pipeline's survey, training and store (nothing simulated twice) but no
    optimizer checkpoints: the comparison starts afresh."""
    import shutil

    ws = _ws(tmp)
    shutil.copytree(_ws(src).state_dir, ws.state_dir, dirs_exist_ok=True)
    for p in ws.state_dir.glob("mdpso_*.npz"):
        p.unlink()
    for name in ("survey", "training"):
        shutil.copytree(_ws(src).study_dir(name), ws.study_dir(name), dirs_exist_ok=True)
    return ws


@pytest.fixture(scope="module")
def pipeline(tmp_path_factory):
    """Every study at smoke scale, run once by ``tnmjx study all``."""
    tmp = tmp_path_factory.mktemp("studies")
    rc = tnmjx_main(["study", "all", "--scale", "smoke", "--results", str(tmp / "results"),
                     "--renders", str(tmp / "renders"), "--quiet", "--workers", "1"])
    return tmp, rc


def test_pipeline_runs_every_study_to_a_report(pipeline):
    tmp, rc = pipeline
    assert rc == 0
    ws = _ws(tmp)
    for name in studies.STUDIES:
        res = read_json(ws.study_dir(name) / "results.json")
        assert res["complete"], (name, res["progress"])
        report = (ws.study_dir(name) / "report.md").read_text()
        assert report.startswith("# ") and "Status: complete" in report
        # every figure the report links exists
        assert f"[report]({name}/smoke/report.md)" in (ws.results / "README.md").read_text()
        for line in report.splitlines():
            if line.startswith("!["):
                target = line[line.index("](") + 2:-1]
                assert (ws.study_dir(name) / target).is_file(), (name, target)


def test_survey_data_set_and_beta(pipeline):
    tmp, _ = pipeline
    ws = _ws(tmp)
    res = read_json(ws.study_dir("survey") / "results.json")
    sc = ws.scale
    assert len(res["rows"]) == sc.survey_subgraphs * sc.survey_nodes
    # each subgraph holds distinct combinations
    for s in range(sc.survey_subgraphs):
        combos = [r["combination"] for r in res["rows"] if r["subgraph"] == s]
        assert len(set(combos)) == sc.survey_nodes
    beta = json.loads((ws.state_dir / "beta.json").read_text())
    ok = [r["fuel"] for r in res["rows"] if r["success"]]
    if ok:
        assert beta["beta"] == pytest.approx(1.5 * max(ok))
    else:
        assert beta["beta"] == 1.0 and "default" in beta["source"]
    from tnmjx.recommend import load_dataset

    ds = load_dataset(ws.state_dir / "dataset")
    assert ds.metadata["beta"] == beta["beta"] and ds.done.all()
    f = np.array([r["objective"] for r in res["rows"]]).reshape(ds.f.shape)
    np.testing.assert_allclose(ds.f, f)


def test_refine_scans_the_noise_at_each_optimum_and_differences_at_its_step(pipeline):
    from tnmjx.design import Design
    from tnmjx.evaluate.keys import key_of, resolve

    tmp, _ = pipeline
    ws = _ws(tmp)
    sc = ws.scale
    res = read_json(ws.study_dir("refine") / "results.json")
    cmp_runs = read_json(ws.study_dir("compare") / "results.json")["runs"]
    ev = ws.evaluator()
    try:
        sim = resolve(ev.config.sim)
        for name, r in res["runs"].items():
            scan = r["scan"]
            n_dirs, n_steps = np.shape(scan["f"])
            assert (n_dirs, n_steps) == (sc.sqp_scan_dirs, len(sc.sqp_scan_steps))
            assert scan["steps"] == sorted(sc.sqp_scan_steps) and r["step"] == scan["step"]  # the scan's step
            assert scan["f0"] == r["f0"] == cmp_runs[name]["f"]  # the optimum itself, as the comparison found it
            f = np.asarray(scan["f"])
            small = f[:, np.asarray(scan["steps"]) <= scan["small"]]
            assert scan["sigma"] == pytest.approx(small.std(ddof=1)) and scan["bias"] == pytest.approx(
                small.mean() - r["f0"])
            if r["gain_in_noise"] is not None:
                assert r["gain_in_noise"] == pytest.approx((r["f0"] - r["f"]) / scan["sigma"])
            # the scanned designs were simulated: in the store, with the objectives the scan records
            combo = Design.from_dict(r["design0"]).combination
            designs = [Design(tuple(x), combo) for x in np.reshape(scan["points"], (n_dirs * n_steps, -1))]
            keys = [key_of(d, ev.scenario, sim) for d in designs]
            assert len(ev.store.get(set(keys))) == n_dirs * n_steps
            assert ev(designs)[0] == pytest.approx(f.ravel(), rel=1e-12)  # store lookups
    finally:
        ev.close()
    report = (ws.study_dir("refine") / "report.md").read_text()
    assert "Noise scan" in report and "noise floors" in report
    import inspect

    from tnmjx.optimize import SCAN_STEPS, noise_scan

    assert SCALES["paper"].sqp_scan_steps == SCAN_STEPS  # the paper scale scans the full ladder
    # every scale's small and snr are noise_scan's own defaults unless it says otherwise; the scans use them
    defaults = inspect.signature(noise_scan).parameters
    assert (SCALES["paper"].sqp_scan_small, SCALES["paper"].sqp_scan_snr) == (defaults["small"].default,
                                                                              defaults["snr"].default)
    assert all((r["scan"]["small"], r["scan"]["snr"]) == (sc.sqp_scan_small, sc.sqp_scan_snr)
               for r in res["runs"].values())
    assert (ws.study_dir("refine") / "noise_scan.png").is_file()
    # the design table, written after the refinement, says what the noise floor means for the optima
    table = read_json(ws.study_dir("table") / "results.json")
    assert table["noise"] == {n: {k: r["scan"][k] for k in ("sigma", "bias", "small")} for n, r in res["runs"].items()}
    assert "the refinement's noise scan puts its noise floor" in (ws.study_dir("table") / "report.md").read_text()


def test_refine_report_of_results_from_before_the_noise_scan(pipeline, tmp_path):
    import shutil

    src, _ = pipeline
    ws = _ws(tmp_path)
    shutil.copytree(_ws(src).study_dir("refine"), ws.study_dir("refine"), dirs_exist_ok=True)
    path = ws.study_dir("refine") / "results.json"
    res = read_json(path)
    new = ("scan", "step", "gain_in_noise")
    old = {n: {k: v for k, v in r.items() if k not in new} for n, r in res["runs"].items()}
    path.write_text(json.dumps({**res, "runs": old}))
    studies.rewrite("refine", ws)
    report = (ws.study_dir("refine") / "report.md").read_text()
    assert "step 0.001 (these results predate the noise scan)" in report
    assert "Noise scan" not in report and "luckier draw" not in report and "| - |" in report


def test_training_table_covers_every_lambda(pipeline):
    tmp, _ = pipeline
    ws = _ws(tmp)
    res = read_json(ws.study_dir("training") / "results.json")
    assert sorted(float(k) for k in res["runs"]) == sorted(ws.scale.lambdas)
    for r in res["runs"].values():
        # relative to the results folder, so a clone elsewhere reads the same results
        assert 0.0 <= r["best"]["sign_acc"] <= 1.0 and not Path(r["checkpoint"]).is_absolute()
        assert (ws.results / r["checkpoint"]).is_file()
    assert "lambda_cycle study" in (ws.study_dir("training") / "report.md").read_text()
    cf = res["context_free"]
    assert cf["chance"] == 0.5 and all(0.0 <= cf[k] <= 1.0 for k in ("combination_mean", "attribute_levels"))
    assert "Against rankers that ignore the continuous design" in (ws.study_dir("training") / "report.md").read_text()


def _ranker_dataset(f_of, n_sub=40, n=12, seed=3):
    """A data set over the tethernet catalogue's features whose objective is ``f_of(features, x)``."""
    from tnmjx.design import catalogue
    from tnmjx.recommend import SubgraphDataset

    rng = np.random.default_rng(seed)
    feats = catalogue.feature_matrix()
    nodes = np.stack([rng.choice(len(feats), n, replace=False) for _ in range(n_sub)])
    x = rng.uniform(size=(n_sub, 17))
    f = np.stack([f_of(feats[nodes[s]], x[s]) for s in range(n_sub)])
    return SubgraphDataset(nodes=nodes, x=x, f=f, v=np.zeros_like(f), done=np.ones(n_sub, bool),
                           features=feats, metadata={})


def _levels(z):
    """Each attribute's level index (0, 1, ...) in the catalogue, for a (n, 7) feature array."""
    from tnmjx.design import catalogue

    feats = catalogue.feature_matrix()
    return np.stack([np.searchsorted(np.unique(feats[:, k]), z[:, k]) for k in range(z.shape[1])], 1)


def _additive(z):
    """An objective additive in the attributes, an integer code of the combination (no two combinations tie)."""
    lv = _levels(z)
    return lv[:, 0] + 5.0 * lv[:, 3] + 15.0 * lv[:, 5] + 45.0 * lv[:, 6]  # thruster, material, N_k, K_cls


def test_context_free_rankers_score_what_they_can_and_cannot_see():
    from studies.training import context_free_rankers

    tr, va = np.arange(30), np.arange(30, 40)
    # additive in the attributes and the same for every continuous design: the additive ranker orders it exactly
    ds = _ranker_dataset(lambda z, x: _additive(z))
    cf = context_free_rankers(ds, tr, va)
    assert cf["attribute_levels"] == pytest.approx(1.0) and cf["combination_mean"] > 0.8
    # the attributes' effect changes sign with the continuous design: a ranker that ignores it is at chance
    ds = _ranker_dataset(lambda z, x: _additive(z) * (1.0 if x[0] > 0.5 else -1.0))
    cf = context_free_rankers(ds, tr, va)
    assert abs(cf["attribute_levels"] - 0.5) < 0.15 and abs(cf["combination_mean"] - 0.5) < 0.15
    # nodes not evaluated (NaN) are left out of the fit and of the count: the additive objective is still ordered
    # exactly, where a NaN let into either would spoil every score
    ds = _ranker_dataset(lambda z, x: _additive(z))
    f = ds.f.copy()
    f[tr[0], :6] = np.nan
    f[va[0], :6] = np.nan
    cf = context_free_rankers(dataclasses_replace(ds, f=f), tr, va)
    assert cf["attribute_levels"] == pytest.approx(1.0) and cf["combination_mean"] > 0.8


def test_compare_runs_share_the_initial_population(pipeline):
    tmp, _ = pipeline
    ws = _ws(tmp)
    res = read_json(ws.study_dir("compare") / "results.json")
    runs = res["runs"]
    assert set(runs) == {"integer", "gnn"}
    for r in runs.values():
        h = r["history"]
        assert [e["iteration"] for e in h] == list(range(1, len(h) + 1))
        assert all(b["best_f"] <= a["best_f"] or b["best_v"] < a["best_v"] for a, b in zip(h, h[1:], strict=False))
        assert h[0]["n_evals"] == ws.scale.pop
        # a coordinate the whole swarm collapsed onto holds the best design's value
        for c in r["collapsed"]:
            assert c["value"] == r["best_design"]["continuous"][c["name"]]
    # the same seeded initial population: identical first-iteration best
    assert runs["integer"]["history"][0]["best_f"] == runs["gnn"]["history"][0]["best_f"]
    assert runs["gnn"]["n_evals_with_dataset"] == runs["gnn"]["n_evals"] + res["n_dataset"]
    # the stall count each record keeps is SPEC's rule replayed over its history, and its checkpoint's
    for name, r in runs.items():
        assert r["stall"] == {"count": _stall_count(r["history"], 1e-5), "iters": 15, "tol": 1e-5}, name
        ck = load_checkpoint(studies.module("compare").checkpoint_path(ws, name))
        assert r["stall"]["count"] == ck.state.stall_count


def test_compare_roughness_tells_the_objective_s_roughness_from_its_slope(tmp_path):
    from studies.common import pyplot
    from studies.compare import RUNS, _plot_roughness, _rough_points, roughness, roughness_text
    from tnmjx.design import variables

    rng = np.random.default_rng(3)
    names = [v.name for v in variables.CONTINUOUS]
    lo, span = np.asarray(variables.LOWER), np.asarray(variables.UPPER) - np.asarray(variables.LOWER)
    centre = rng.uniform(0.2, 0.8, 17)
    # a swarm closed in on one design, as at a run's end: designs 1e-4 to 1e-2 apart
    u = centre + np.repeat([2e-4, 5e-4, 2e-3], 100)[:, None] * rng.uniform(-1, 1, (300, 17))

    def rows(fuel, combination=164):
        return [{"combination": combination, "success": True, "fuel": float(f),
                 **dict(zip(names, lo + x * span, strict=True))} for x, f in zip(u, fuel, strict=True)]

    slope = 0.01 + 1e-2 * u[:, 0]  # a slope of 1e-2 kg a range
    rough = 0.01 + 5e-6 * rng.standard_normal(len(u))  # roughness only
    # another combination's missions, and a failed one, are not counted
    other = rows(rough, combination=3) + [{**rows(rough)[0], "success": False}]
    out = roughness(rows(slope) + other, {"gnn": 164})["gnn"]
    assert out["combination"] == 164 and out["missions"] == len(u)
    assert [(b["from"], b["to"]) for b in out["bins"]] == [(0.0, 1e-3), (1e-3, 3e-3), (3e-3, 1e-2), (1e-2, 3e-2),
                                                            (3e-2, 1e-1)]
    assert sum(b["pairs"] for b in out["bins"]) <= len(u) * (len(u) - 1) // 2
    med = [b["median"] for b in out["bins"] if b["pairs"]]
    assert len(med) >= 3 and all(a < b for a, b in itertools.pairwise(med))  # the slope's grow with the distance
    assert all(b["median"] < 1e-2 * b["to"] for b in out["bins"] if b["pairs"])
    runs = {n: {"stall": {"count": 0, "iters": 15, "tol": 1e-5}} for n in RUNS}
    assert "shrinks with the distance: there the slope shows" in roughness_text({"roughness": {"gnn": out},
                                                                                 "runs": runs})
    out = roughness(rows(rough), {"gnn": 164})["gnn"]
    near = [b for b in out["bins"] if b["pairs"] and b["to"] <= 1e-2]  # what the text reads
    assert len(near) == 3 and all(b["median"] == pytest.approx(5e-6 * 0.954, rel=0.3) for b in near)  # |N(0, 2s^2)|
    text = roughness_text({"roughness": {"gnn": out}, "runs": runs})
    assert "barely shrinks with the distance" in text and "it is roughness" in text
    smallest = min(b["median"] for b in near)
    assert f"stall tolerance of 1e-05 kg is {1e-5 / smallest:.2g} times" in text
    assert roughness_text({"roughness": roughness(rows(rough)[:1], {"gnn": 164}), "runs": runs}) == ""
    # the figure: a point per bin that holds a pair, at the bin's centre
    res = {"roughness": {"gnn": out}, "runs": runs}
    pts = _rough_points(res)["gnn"]
    assert [p[0] for p in pts] == pytest.approx([5e-4, 3e-3 ** 0.5 * 1e-3 ** 0.5, 3e-3 ** 0.5 * 1e-2 ** 0.5,
                                                 1e-2 ** 0.5 * 3e-2 ** 0.5][:len(pts)])
    assert _plot_roughness(pyplot(), res, tmp_path / "roughness.png").stat().st_size > 10_000


def _stall_count(history: list[dict], tol: float) -> int:
    """SPEC section 9's stall count after ``history``: iterations since the best last improved by more than
    ``tol`` (in v while infeasible, in f once feasible; becoming feasible is an improvement)."""
    ref_f = ref_v = math.inf
    count = 0
    for e in history:
        f, v = e["best_f"], e["best_v"]
        improved = ref_v - v > tol if v > 0 else (ref_v > 0 or ref_f - f > tol)
        ref_f, ref_v, count = (f, v, 0) if improved else (ref_f, ref_v, count + 1)
    return count


def test_compare_report_names_the_coordinates_the_swarm_collapsed_onto():
    from studies.compare import collapsed_text

    hist = [{"iteration": i, "diversity": d} for i, d in enumerate([0.5, 0.0, 0.2, 0.0, 0.0], start=1)]
    runs = {"integer": {"collapsed": [], "history": hist},
            "gnn": {"collapsed": [{"name": "L_net", "index": 15, "value": 25.0, "bound": "upper", "frozen": True},
                                  {"name": "v_1", "index": 8, "value": 0.5, "bound": None, "frozen": False}],
                    "history": hist}}
    text = collapsed_text(runs)
    assert "GNN-aided MDPSO L_net = 25 (upper bound), v_1 = 0.5, still moving, with D_c at 0 since iteration 4." in text
    assert "integer-coded" not in text
    # records without the count (or with nothing collapsed) say nothing
    assert collapsed_text({"integer": {"history": hist}, "gnn": {"collapsed": [], "history": hist}}) == ""


def test_convergence_measure():
    from studies.compare import convergence

    h = [{"iteration": i + 1, "best_f": f, "n_evals": 10 * (i + 1)}
         for i, f in enumerate([10.0, 5.0, 1.0, 0.02, 0.0200005, 0.02])]
    c = convergence(h)
    # range 9.98, lowest 0.5 % = 0.0499 above the minimum 0.02: first reached at iteration 4
    assert c["iteration_converged"] == 4
    assert c["evals_to_within_1e-4"] == 40


def test_pace_goes_by_every_run_of_the_store_when_the_latest_was_short():
    from studies.compare import _pace

    sc = SCALES["paper"]  # population 100, cap 200
    runs = {"integer": {"n_iter": 8, "n_evals": 800}, "gnn": {"n_iter": 7, "n_evals": 700}}
    long_run = {"missions": 4000, "running_s": 120000.0, "per_min": 2.0,
                "last_missions": 270, "last_running_s": 8100.0, "last_per_min": 3.0}
    res = {"runs": runs, "n_dataset": 3000, "store_missions": 4400, "throughput": long_run}
    text = _pace(res, sc)  # 270 missions: one iteration of both (200) and more; its own 3.0 a minute
    assert "simulated 270 missions in 135.0 min (3.00 missions a minute). At that rate" in text
    assert "takes about 1.1 h" in text and "(192 + 193) at most 214 h" in text  # 200 / 3 min; 385 x 100 / 3
    short = dict(long_run, last_missions=11, last_running_s=390.0, last_per_min=11 / 6.5)
    text = _pace(dict(res, throughput=short), sc)  # 11 missions: the store's 2.0 a minute over 33.3 h instead
    assert "simulated 11 missions in 6.5 min (1.69 missions a minute). That is less than one iteration" in text
    assert "the store simulated 4000 missions in 33.3 h (2.00 missions a minute). At that rate" in text
    assert "takes about 1.7 h" in text and "(192 + 193) at most 321 h" in text
    # a store whose only run is the latest: nothing else to go by
    only = dict(short, missions=11, running_s=390.0, per_min=11 / 6.5)
    text = _pace(dict(res, throughput=only), sc)
    assert "less than one iteration" not in text and "(1.69 missions a minute). At that rate" in text
    assert "stall rule ends" not in text  # records without their stall counts


def test_iteration_costs_are_the_steps_of_the_cumulative_simulation_time():
    from studies.compare import _iteration_costs

    hist = [{"iteration": i, "best_f": 1.0, "sim_s": 10.0 * i * i} for i in range(1, 6)]  # 10, 30, 50, 70, 90
    assert _iteration_costs(hist).tolist() == [50.0, 70.0, 90.0]
    assert _iteration_costs(hist, last=9).tolist() == [10.0, 30.0, 50.0, 70.0, 90.0]  # the first too
    # counted from iteration 3 on: the 3rd's own cost is not known (it may hold earlier iterations' missions)
    late = [{k: v for k, v in e.items() if k != "sim_s" or e["iteration"] >= 3} for e in hist]
    assert _iteration_costs(late, last=9).tolist() == [70.0, 90.0]
    assert _iteration_costs(late[:3]).size == 0 and _iteration_costs([]).size == 0


def test_pace_says_what_the_stall_rule_leaves_each_run():
    from studies.compare import _pace

    sc = SCALES["paper"]  # population 100, cap 200, stall rule 15 iterations beyond 1e-5

    def rec(count, per_iter_s, n_iter=20):  # cumulative simulation time, counted from iteration 3
        hist = [{"iteration": i, "best_f": 0.02} for i in range(1, 3)]
        hist += [{"iteration": i, "best_f": 0.02, "sim_s": per_iter_s * (i - 2)} for i in range(3, n_iter + 1)]
        return {"n_iter": n_iter, "n_evals": 100 * n_iter, "history": hist,
                "stall": {"count": count, "iters": 15, "tol": 1e-5}}

    runs = {"integer": rec(3, 3600.0), "gnn": rec(10, 7200.0)}
    tp = {"missions": 4000, "running_s": 120000.0, "per_min": 2.0, "last_missions": 11,
          "last_running_s": 390.0, "last_per_min": 11 / 6.5, "last_busy": 1.6}
    res = {"runs": runs, "n_dataset": 3000, "store_missions": 4400, "throughput": tp}
    text = _pace(res, sc)
    # at most: each run's latest iterations (1 and 2 worker-h) on 1.6 workers, however short the latest run was
    assert ("The runs' latest iterations took 1.00 and 2.00 worker-h of simulation each (integer-coded MDPSO, "
            "GNN-aided MDPSO; the median of the last three): on the 1.60 workers") in text
    assert "one iteration of each run takes about 1.9 h" in text  # 3 worker-h / 1.6
    assert "before the cap of 200 (180 + 180) at most 338 h (14.1 days)" in text  # 180 x 3 / 1.6
    assert "less than one iteration" not in text and "At that rate" not in text
    # at the least: the iterations the stall rule leaves, 12 x 1 h + 5 x 2 h = 22 worker-h, 13.75 h on 1.6
    assert ("stall rule ends a run once its best has gone 15 iterations in a row without improving by more than "
            "1e-05: so far integer-coded MDPSO has gone 3, GNN-aided MDPSO has gone 10.") in text
    assert "If neither improves again, they end after 12 and 5 more iterations" in text
    assert "about 22 worker-h, some 14 h on 1.60 workers. That is the soonest" in text
    assert "the latest alone" not in text  # every iteration cost the same
    # the median of the last three iterations: one dear iteration among them does not move it, and the
    # estimates are given at its cost too (21 x 2 = 42 worker-h: 12 x 1 + 5 x 42 = 222 worker-h, 139 h on 1.6)
    runs["gnn"]["history"][-1]["sim_s"] += 20 * 7200.0
    text = _pace(res, sc)
    assert ("took 1.00 and 2.00 worker-h of simulation each (integer-coded MDPSO, GNN-aided MDPSO; the median of "
            "the last three; the latest alone: GNN-aided MDPSO 42.00): on the 1.60 workers") in text
    assert ("about 22 worker-h, some 14 h on 1.60 workers; at the cost of the latest alone, about 222 worker-h, "
            "some 139 h on 1.60 workers. That is the soonest") in text
    runs["gnn"]["history"][-1]["sim_s"] -= 20 * 7200.0 - 0.2 * 7200.0  # within a quarter of the median
    assert "the latest alone" not in _pace(res, sc)
    runs["gnn"]["history"][-1]["sim_s"] -= 0.2 * 7200.0
    # without a busy count: the store's rate for the cap, worker-hours only for the stall rule
    text = _pace({**res, "throughput": {**tp, "last_busy": None}}, sc)
    assert "At that rate one iteration of both runs (200 missions) takes about 1.7 h" in text
    assert "took 1.00 and 2.00 worker-h of simulation each" in text and "about 22 worker-h. That is" in text
    # a finished run is left out
    one = {"integer": {**runs["integer"], "done": True}, "gnn": rec(14, 7200.0)}
    text = _pace({**res, "runs": one}, sc)
    assert "The run' latest" not in text and "The run's latest iterations took 2.00 worker-h" in text
    assert "so far GNN-aided MDPSO has gone 14." in text and "integer-coded MDPSO has gone" not in text
    assert "If it does not improve again, it ends after 1 more iteration:" in text
    # a run whose cost is not known: the store's rate, and the iterations only; one whose count is not: no rule
    bare = {**runs, "gnn": {**runs["gnn"], "history": runs["gnn"]["history"][:2]}}
    text = _pace({**res, "runs": bare}, sc)
    assert "At that rate" in text and "worker-h" not in text and "they end after 12 and 5 more iterations." in text
    # a run counted for its last two iterations only: one iteration's cost known, the median of that one
    late = [{k: v for k, v in e.items() if k != "sim_s" or e["iteration"] > 18} for e in rec(10, 7200.0)["history"]]
    text = _pace({**res, "runs": {**runs, "gnn": {**runs["gnn"], "history": late}}}, sc)
    assert "took 1.00 and 2.00 worker-h of simulation each" in text and "the median of the last ones counted" in text
    nocount = {**runs, "gnn": {k: v for k, v in runs["gnn"].items() if k != "stall"}}
    assert "stall rule ends" not in _pace({**res, "runs": nocount}, sc)


def _run_record(fs, vs=None, per_iter=10):
    """A run's record as the comparison keeps it, from its best objective (and violation) per iteration."""
    from studies.compare import convergence

    vs = [0.0] * len(fs) if vs is None else vs
    h = [{"iteration": k + 1, "best_f": f, "best_v": v, "n_evals": per_iter * (k + 1)}
         for k, (f, v) in enumerate(zip(fs, vs, strict=True))]
    return {"f": fs[-1], "feasible": vs[-1] == 0, "history": h, "convergence": convergence(h)}


def test_convergence_compared_measures_both_runs_against_the_better_optimum():
    from studies.compare import convergence_compared

    # the integer-coded run settles at once on a worse optimum: by its own optimum it converged first
    # (10 evaluations against 30), but it never comes within 1e-4 of the GNN-aided run's
    runs = {"integer": _run_record([0.05, 0.05, 0.05]), "gnn": _run_record([0.06, 0.03, 0.02])}
    text = convergence_compared(runs, 100)
    assert "came within 1e-4 kg of its optimum after 10 evaluations" in text
    assert "GNN-aided MDPSO at iteration 3 after 30 (130 with the data set's 100)" in text
    assert "GNN-aided MDPSO found the better optimum (0.02 against 0.05)" in text
    assert "integer-coded MDPSO never did and GNN-aided MDPSO 30 (130 with the data set)" in text
    assert text.endswith("So the GNN-aided run needed fewer evaluations, as the study reports.")
    assert convergence_compared(runs, 100, before_sqp=True) == text.replace(
        "Convergence:", "Convergence of the MDPSO runs (their optima before SQP):", 1)
    # both reach one optimum, the GNN-aided run first, but only without the data set's missions
    runs = {"integer": _run_record([0.05, 0.03, 0.02]), "gnn": _run_record([0.05, 0.02, 0.02])}
    text = convergence_compared(runs, 100)
    assert "Both found the same objective, 0.02" in text
    assert "integer-coded MDPSO needed 30 evaluations and GNN-aided MDPSO 20 (120 with the data set)" in text
    assert text.endswith("as the study reports, though not once the data set's missions are counted.")
    # the GNN-aided run gets within 1e-4 of the better optimum later than the other
    runs = {"integer": _run_record([0.05, 0.02, 0.02]), "gnn": _run_record([0.05, 0.03, 0.02005])}
    assert convergence_compared(runs, 0).endswith("needed more evaluations, not fewer as the study reports.")
    runs = {"integer": _run_record([0.05, 0.02]), "gnn": _run_record([0.05, 0.02])}
    assert convergence_compared(runs, 0).endswith("as many evaluations: the study's advantage does not show here.")
    # feasibility first: an infeasible run's lower objective is not the better optimum, nor a target
    runs = {"integer": _run_record([0.05, 0.04]), "gnn": _run_record([0.05, 0.001], vs=[0.0, 1.0])}
    text = convergence_compared(runs, 0)
    assert "integer-coded MDPSO found the better optimum (0.04 against 0.001, infeasible)" in text
    assert text.endswith("did not reach the better optimum; the study reports it converging sooner.")
    runs = {"integer": _run_record([0.05], vs=[2.0]), "gnn": _run_record([0.05], vs=[1.0])}
    assert "Neither run found a feasible design" in convergence_compared(runs, 0)


def test_table_and_renders(pipeline):
    tmp, _ = pipeline
    ws = _ws(tmp)
    res = read_json(ws.study_dir("table") / "results.json")
    cols = res["columns"]
    assert set(cols) == {"baseline", "integer", "gnn"}
    for n in ("integer", "gnn"):
        assert cols[n]["fuel_ratio"] == pytest.approx(cols[n]["outcome"]["fuel"] / cols["baseline"]["outcome"]["fuel"])
    report = (ws.study_dir("table") / "report.md").read_text()
    assert "Where tnmjx differs from the study" in report and "fuel ratio" in report
    # the finished comparison's convergence, measured against the better of the two optima, in both reports
    cmp_report = (ws.study_dir("compare") / "report.md").read_text()
    feasible = [r["feasible"] for r in read_json(ws.study_dir("compare") / "results.json")["runs"].values()]
    # the table's columns are the optima after SQP; its convergence note says it speaks of those before
    assert "Convergence: integer-coded MDPSO converged at iteration" in cmp_report
    assert "Convergence of the MDPSO runs (their optima before SQP): integer-coded MDPSO converged" in report
    for text in (report, cmp_report):
        # a smoke mission is too short to close the net: then no common optimum is measured
        assert ("To come within 1e-4 kg of the better optimum" in text) == any(feasible)
        assert ("Neither run found a feasible design" in text) == (not any(feasible))
    assert "The two optima's continuous variables differ by at most" in report
    from PIL import Image

    for shot in (res["baseline_renders"], res["optimum_capture"]["renders"]):
        assert shot["frames"] and shot["video"] and ws.render_file(shot["video"]).is_file()
        assert shot["frame_times"][0] == 0.0
        for f in shot["frames"]:
            img = np.asarray(Image.open(ws.result_file(f)).convert("RGB"), dtype=float)
            assert img.shape[:2] == (ws.scale.height, ws.scale.width)
            assert img.std() > 10.0, f  # not a blank frame


def test_table_says_how_far_apart_the_two_optima_are():
    from studies.common import design_row
    from studies.table import _optima_compared
    from tnmjx import baseline
    from tnmjx.design import variables

    a = baseline()
    near = a.replace(dx_1=a["dx_1"] + 0.01 * (variables.UPPER[0] - variables.LOWER[0]))
    far = a.replace(dx_1=variables.UPPER[0])
    cols = {"integer": {"outcome": {"fuel": 0.02}}, "gnn": {"outcome": {"fuel": 0.019}}}
    text = _optima_compared({"integer": design_row(a), "gnn": design_row(near)}, cols)
    assert "differ by at most 1 % of a variable's range (dx_1)" in text and "are the same" in text
    assert "their fuel by 0.001 kg (5 %)" in text and "momentum alone" in text
    text = _optima_compared({"integer": design_row(a), "gnn": design_row(far)}, cols)
    assert "momentum" not in text


def test_table_scores_the_baseline_as_the_store_would(pipeline, tmp_path):
    """The table takes the baseline's outcome from the baseline study's recorded mission instead of simulating
    it again: the evaluator, simulating it afresh into an empty store, gives the same bits."""
    from tnmjx import baseline

    tmp, _ = pipeline
    ws = _ws(tmp)
    col = read_json(ws.study_dir("table") / "results.json")["columns"]["baseline"]
    beta, _ = ws.beta()
    fresh = Workspace(ws.scale, tmp_path / "results", tmp_path / "renders", progress=False)
    ev = fresh.evaluator(beta=beta)
    try:
        ev([baseline()])
        r = ev.last
        assert r.simulated == 1
    finally:
        ev.close()
    assert (col["f"], col["v"]) == (float(r.objective[0]), float(r.violation[0]))
    assert col["outcome"] == {"fuel": float(r.fuel[0]), "cqi": float(r.cqi[0]), "n_locked": int(r.n_locked[0]),
                              "success": bool(r.success[0]), "failure": str(r.failure[0])}


def test_table_on_an_unfinished_comparison_is_provisional_and_says_so(pipeline, tmp_path, capsys):
    """A comparison that runs for days gets a table and renders of its best designs so far, marked
    incomplete and pointing at the comparison; one with a run short of its first iteration is refused,
    naming that run; once the comparison has finished, the table is complete."""
    import shutil

    src, _ = pipeline
    ws = _ready_to_compare(src, tmp_path)
    shutil.copytree(_ws(src).study_dir("baseline"), ws.study_dir("baseline"), dirs_exist_ok=True)
    table = studies.module("table")
    cut = studies.module("compare").run(ws, StopAfter(1))  # the integer-coded run's first iteration only
    n_runs = 1
    assert not cut["complete"] and "gnn" not in cut["runs"], cut["progress"]
    with pytest.raises(DesignError, match="GNN-aided MDPSO"):
        table.run(ws, Budget())
    assert not (ws.results / "table").exists()  # nothing written
    for k in range(2, 30):
        cut = studies.module("compare").run(ws, StopAfter(k))
        n_runs += 1
        if {"integer", "gnn"} <= set(cut["runs"]) and not cut["complete"]:
            break
    assert {"integer", "gnn"} <= set(cut["runs"]) and not cut["complete"], cut["progress"]
    rc = tnmjx_main(["study", "table", "--scale", "smoke", "--results", str(ws.results), "--renders",
                     str(ws.renders), "--quiet", "--workers", "1"])
    assert rc == 0
    assert "run `tnmjx study compare --scale smoke` to go on" in capsys.readouterr().out
    res = read_json(ws.study_dir("table") / "results.json")
    assert not res["complete"] and res["progress"].startswith("a provisional table")
    for n in ("integer", "gnn"):  # the best designs so far, as the comparison reports them
        assert res["columns"][n]["design"] == cut["runs"][n]["best_design"]
        assert res["columns"][n]["f"] == pytest.approx(cut["runs"][n]["f"])
    assert all(ws.result_file(f).is_file() for f in res["optimum_capture"]["renders"]["frames"])
    report = (ws.study_dir("table") / "report.md").read_text()
    assert "**Status: incomplete**" in report and "The optimizer comparison has not finished" in report
    assert (f"integer-coded MDPSO at iteration {cut['runs']['integer']['n_iter']}, GNN-aided MDPSO at iteration "
            f"{cut['runs']['gnn']['n_iter']}") in report
    assert "Convergence cannot be judged yet" in report and "converged at iteration" not in report
    assert "| table | smoke | incomplete | a provisional table" in (ws.results / "README.md").read_text()
    studies.module("compare").report(ws)  # the unfinished comparison's report points at the provisional table
    link = "[its latest table](../../table/smoke/report.md) is of integer-coded MDPSO at iteration"
    assert link in (ws.study_dir("compare") / "report.md").read_text()
    assert (ws.study_dir("compare") / "../../table/smoke/report.md").is_file()
    assert studies.module("compare").run(ws, Budget())["complete"]
    # every run of the comparison, stopped or finished, is in its run log, and its report gives the total
    log = read_json(ws.study_dir("compare") / "results.json")["run_log"]
    assert len(log) == n_runs + 1 and len({e["started"] for e in log}) == len(log)
    _report = lambda ws, n: (ws.study_dir(n) / "report.md").read_text()  # noqa: E731
    since = log[0]["started"][:16].replace("T", " ")
    assert (f"The {n_runs + 1} runs recorded on these results since {since} UTC took "
            f"{sum(e['wall_s'] for e in log) / 60:.1f} min in all.") in _report(ws, "compare")
    res = table.run(ws, Budget())
    assert res["complete"] and res["progress"] == "table and renders written"
    assert "has not finished" not in (ws.study_dir("table") / "report.md").read_text()


def test_a_workspace_on_several_workers_cuts_one_shape_into_small_batches(tmp_path):
    """Many particles of one shape and step count spread over the workers instead of holding one of them."""
    from studies.common import DISTRIBUTED_BATCH
    from tnmjx import baseline
    from tnmjx.design import reference_scenario
    from tnmjx.evaluate.evaluator import ShapeModelCache, plan_batches

    designs = [baseline().replace(dx_1=baseline()["dx_1"] + 1e-3 * i) for i in range(10)]  # one shape and step
    sizes = {}
    for workers in (1, 2):
        ws = Workspace(SCALES["smoke"], tmp_path / f"r{workers}", tmp_path / "x", workers, progress=False)
        ev = ws.evaluator()
        try:
            batches = plan_batches(designs, reference_scenario(), ev.config, ShapeModelCache())
        finally:
            ev.close()
        sizes[workers] = [len(b.items) for b in batches]
    assert sizes[1] == [8, 2]  # one process: the C engine on every core, large batches
    assert max(sizes[2]) == DISTRIBUTED_BATCH and sum(sizes[2]) == 10 and len(sizes[2]) >= 3


def test_budget_stops_cleanly_and_resumes_without_simulating_twice(tmp_path):
    ws = _ws(tmp_path)
    res = studies.module("survey").run(ws, Budget(minutes=1e-6))
    assert not res["complete"] and "missions in the store" in res["progress"]
    assert "Status: incomplete" in (ws.study_dir("survey") / "report.md").read_text()
    with Store(ws.store_path) as st:
        n_first = len(st)
    assert 0 < n_first < ws.scale.survey_subgraphs * ws.scale.survey_nodes
    # the unfinished survey reports the missions it has: every stored one, read back, none simulated again
    assert len(res["rows"]) == n_first and "provisional" in res["beta_source"]
    assert {row["failure"] for row in res["rows"]} <= {"none", "tension", "numerical"}
    assert "Outcomes so far" in (ws.study_dir("survey") / "report.md").read_text()
    assert (ws.study_dir("survey") / "fuel_vs_attributes.png").is_file()
    with Store(ws.store_path) as st:
        assert len(st) == n_first
    res = studies.module("survey").run(ws, Budget())
    assert res["complete"]
    with Store(ws.store_path) as st:
        n = len(st)
        assert sum(b["size"] for b in st.batches()) == n  # each mission simulated once
        assert st.integrity_check() == "ok"
    assert n == ws.scale.survey_subgraphs * ws.scale.survey_nodes


def test_compare_resumed_after_budget_equals_uninterrupted(pipeline, tmp_path):
    """Runs cut by the budget stand at the same iteration (they take turns); resumed, they finish as uninterrupted."""

    src, _ = pipeline
    ref = read_json(_ws(src).study_dir("compare") / "results.json")
    key = lambda h: [(e["iteration"], e["best_f"], e["best_v"], e["n_evals"]) for e in h]  # noqa: E731
    sim = lambda r: ([e["sim_s"] for e in r["history"]], r["missions_simulated"], r["sim_from_iteration"])  # noqa: E731
    both_cut = 0
    for n in (2, 5, 8, 11):
        ws = _ready_to_compare(src, tmp_path / f"cut{n}")
        cut = studies.module("compare").run(ws, StopAfter(n))
        iters = {name: cut["runs"].get(name, {}).get("n_iter", 0) for name in ("integer", "gnn")}
        if cut["complete"]:
            continue
        # the integer-coded run goes first in each turn: it is level with the GNN-aided run or one ahead
        assert iters["integer"] - iters["gnn"] in (0, 1), (n, iters)
        both_cut += iters["gnn"] >= 1 and not cut["runs"]["gnn"]["done"]
        if iters["gnn"] >= 1:
            assert "take turns" in (ws.study_dir("compare") / "report.md").read_text()
        for name, r in cut["runs"].items():  # each cut history is the start of the uninterrupted one
            assert key(r["history"]) == key(ref["runs"][name]["history"])[: len(r["history"])]
        done = studies.module("compare").run(ws, Budget())
        assert done["complete"]
        for name in ("integer", "gnn"):
            assert key(done["runs"][name]["history"]) == key(ref["runs"][name]["history"])
            # the simulation time: the store's (copied) shares of the missions each iteration asked for first,
            # the same however the budget cut the run
            assert sim(done["runs"][name]) == sim(ref["runs"][name])
    assert both_cut >= 1  # some cut stopped both runs part-way


def test_simulation_cost_counts_a_mission_once_per_run_and_survives_a_reload(tmp_path, capsys):
    from studies.compare import Cost

    k = lambda i: f"{i:016x}" + "0" * 48  # noqa: E731  (an evaluation key's shape: 64 hex digits)
    cost = Cost(start=2)
    cost.add({k(1): 10.0, k(2): 20.0}, 0.5)
    cost.add({k(2): 20.0, k(3): 5.0}, 0.4)  # k(2) again: a store lookup, not counted twice
    assert (cost.missions, cost.sim_s, cost.n_iter) == ([2, 1], [30.0, 5.0], 4)
    assert cost.fits([9.0, 8.0, 0.5, 0.4]) and not cost.fits([9.0, 0.5, 0.4]) and not cost.fits([9.0, 8.0, 0.5, 0.3])
    path = tmp_path / "cost_integer.npz"
    cost.save(path)
    back = Cost.load(path)
    assert back == cost and back.fits([1.0, 1.0, 0.5, 0.4])
    path.write_bytes(b"not a numpy file")
    assert Cost.load(path) is None and "unreadable" in capsys.readouterr().err
    assert Cost.load(tmp_path / "missing.npz") is None


def test_compare_simulation_time_counts_each_runs_new_missions_and_is_replayed_where_missing(pipeline, tmp_path):
    """Per iteration, a run's simulation time is the stored share of the missions it asked for the first time:
    the initial population's are all new, each later iteration's are the missions the store holds for its
    new designs; a run without its count (from before it was kept) is replayed against the store to the same
    figures; one whose store lost an early mission is counted from its next iteration on, and says so."""
    import shutil
    import sqlite3

    from studies import compare as cmp
    from tnmjx.evaluate.keys import key_of
    from tnmjx.optimize import MDPSOParams
    from tnmjx.optimize.encodings import designs_of

    src, _ = pipeline
    ref = read_json(_ws(src).study_dir("compare") / "results.json")
    sc = SCALES["smoke"]
    with sqlite3.connect(_ws(src).store_path) as con:
        share = dict(con.execute("SELECT key, wall_time FROM evaluations"))
    for name in ("integer", "gnn"):
        r = ref["runs"][name]
        assert r["sim_from_iteration"] == 1 and 0 < r["missions_simulated"] <= r["n_evals"]
        sims = [e["sim_s"] for e in r["history"]]
        assert all(b >= a for a, b in zip(sims, sims[1:], strict=False)) and sims[-1] == pytest.approx(r["sim_s"])
    # iteration 1: the seeded initial population, every mission new to each run
    ws = _ws(src)
    problem = cmp._problem(ws, "integer", None)
    x0, combos = problem.initial(sc.pop, sc.seed, MDPSOParams.constrained(pop_size=sc.pop).sampler)
    ev = ws.evaluator()
    try:
        keys = [key_of(d, ev.scenario, ev.config.sim) for d in designs_of(x0[:, :17], combos)]
    finally:
        ev.close()
    first = sum(share[k] for k in set(keys))
    for name in ("integer", "gnn"):
        assert ref["runs"][name]["history"][0]["sim_s"] == pytest.approx(first, rel=1e-12)
    assert ref["runs"]["gnn"]["sim_s_with_dataset"] == pytest.approx(ref["runs"]["gnn"]["sim_s"] + ref["dataset_sim_s"])
    survey = read_json(_ws(src).study_dir("survey") / "results.json")
    assert ref["dataset_sim_s"] == pytest.approx(sum(r["wall_time"] for r in survey["rows"]))
    # the physics steps behind it: every counted mission's stored step, as the store keeps it
    with sqlite3.connect(_ws(src).store_path) as con:
        step = dict(con.execute("SELECT key, timestep FROM evaluations"))
    t_end = sc.sim_config().mission.timeline.t_end
    for name in ("integer", "gnn"):
        seen = cmp.Cost.load(cmp.cost_path(_ws(src), name)).seen
        dts = np.array([dt for k, dt in step.items() if int(k[:16], 16) in seen])
        st, r = ref["steps"][name], ref["runs"][name]
        assert st["missions"] == len(dts) == r["missions_simulated"]
        assert st["sim_s"] == pytest.approx(r["sim_s"], rel=1e-12)
        assert st["mean_timestep"] == pytest.approx(dts.mean(), rel=1e-12) and dts.min() > 0
        assert st["mean_steps"] == pytest.approx(np.mean(t_end / dts), rel=1e-12)
        assert st["s_per_step"] * st["mean_steps"] * st["missions"] == pytest.approx(st["sim_s"], rel=1e-9)
    report = (_ws(src).study_dir("compare") / "report.md").read_text()
    assert "simulation, worker-h" in report and "asked for the first time" in report
    assert cmp.steps_text(ref) in report and "steps a mission" in report
    assert f"integer-coded MDPSO {fmt(ref['runs']['integer']['sim_s'] / 3600, 3)} worker-h for" in report

    # without its counts (a comparison from before they were kept), a run again replays both runs to the same
    wr = _ws(tmp_path / "replayed")
    shutil.copytree(_ws(src).results, wr.results)
    for p in wr.state_dir.glob("cost_*.npz"):
        p.unlink()
    again = studies.module("compare").run(wr, Budget())
    for name in ("integer", "gnn"):
        for k in ("sim_s", "missions_simulated", "sim_from_iteration"):
            assert again["runs"][name][k] == ref["runs"][name][k], (name, k)
        assert cmp.Cost.load(cmp.cost_path(wr, name)).n_iter == ref["runs"][name]["n_iter"]

    # a store that lost an initial mission: a run cut short, its count gone, is counted from its next iteration
    for k in range(3, 30):
        base = _ready_to_compare(src, tmp_path / f"lost{k}")
        wl = Workspace(dataclasses_replace(sc, max_iter=4), base.results, base.renders, progress=False)
        cut = studies.module("compare").run(wl, StopAfter(k))
        if cut["runs"].get("integer", {}).get("n_iter", 0) >= 2 and not cut["runs"]["integer"]["done"]:
            break
    at = cut["runs"]["integer"]["n_iter"]
    cmp.cost_path(wl, "integer").unlink()
    with sqlite3.connect(wl.store_path) as con:
        con.execute("DELETE FROM evaluations WHERE key = ?", (keys[0],))
    done = studies.module("compare").run(wl, Budget())
    r = done["runs"]["integer"]
    assert done["complete"] and r["n_iter"] > at, (at, r["n_iter"])
    assert r["sim_from_iteration"] == at + 1 and "sim_s_with_dataset" not in r
    assert all("sim_s" not in e for e in r["history"][:at]) and all("sim_s" in e for e in r["history"][at:])
    assert done["runs"]["gnn"]["sim_from_iteration"] == 1  # its own count was kept
    report = (wl.study_dir("compare") / "report.md").read_text()
    assert f"of its iterations {at + 1}-{r['n_iter']}" in report and "could not be replayed" in report
    # results written before the count was kept (a report without a run) say so, and what counts it
    old = {n: {k: v for k, v in r.items() if not k.startswith(("sim_", "missions_"))} for n, r in ref["runs"].items()}
    text = cmp.simulation_time({**ref, "runs": old})
    assert text.count("not counted (results from before the count was kept") == 2
    assert "could not be replayed" not in text


def test_steps_text_splits_the_cost_of_a_mission_into_steps_and_time_a_step():
    from studies.compare import steps_text

    runs = {"integer": {"sim_s": 100.0}, "gnn": {"sim_s": 300.0}}
    steps = {"integer": {"missions": 10, "mean_timestep": 1e-4, "mean_steps": 1000.0, "sim_s": 100.0,
                         "s_per_step": 0.01},
             "gnn": {"missions": 10, "mean_timestep": 5e-5, "mean_steps": 2000.0, "sim_s": 300.0,
                     "s_per_step": 0.015}}
    text = steps_text({"runs": runs, "steps": steps})
    assert "integer-coded MDPSO's 10 missions stepped at 1.00e-04 s on average, 1,000 steps a mission, 10 ms" in text
    assert "took 3 x the simulation time of an integer-coded MDPSO one: 2 x the steps, at 1.5 x the time" in text
    one = steps_text({"runs": runs, "steps": {"gnn": steps["gnn"]}})
    assert "GNN-aided MDPSO's 10 missions" in one and "integer-coded" not in one and " x the steps" not in one
    # nothing to say without the steps, or of a run whose simulation time is not known
    assert steps_text({"runs": runs}) == ""
    assert steps_text({"runs": {"integer": {}, "gnn": {}}, "steps": steps}) == ""


def test_compare_stopped_before_its_checkpoints_move_on_still_reports_where_they_stand(pipeline, tmp_path):
    """A run of the comparison that finishes no iteration (the budget spent inside the next one, or at once)
    reports both runs at their checkpoints, as the run before it did, not as 'stopped inside an iteration'."""
    import shutil

    src, _ = pipeline
    ws = _ready_to_compare(src, tmp_path / "cut")
    for k in range(2, 30):  # both runs past their first iteration, not finished
        cut = studies.module("compare").run(ws, StopAfter(k))
        if {"integer", "gnn"} <= set(cut["runs"]) and not cut["complete"]:
            break
    assert {"integer", "gnn"} <= set(cut["runs"]) and not cut["complete"], cut["progress"]
    at = {n: (r["n_iter"], r["f"], r["n_evals"]) for n, r in cut["runs"].items()}
    checked = 0
    for j in range(0, 12):
        wj = _ws(tmp_path / f"again{j}")
        shutil.copytree(ws.results, wj.results)
        res = studies.module("compare").run(wj, StopAfter(j))
        if any(r["n_iter"] > at[n][0] for n, r in res["runs"].items()):
            continue  # this budget let a run finish an iteration
        checked += 1  # the budget stopped the comparison before a run's turn or inside its next iteration
        assert {n: (r["n_iter"], r["f"], r["n_evals"]) for n, r in res["runs"].items()} == at, j
        assert "stopped inside an iteration" not in res["progress"]
        assert res["runs"]["gnn"]["n_evals_with_dataset"] == at["gnn"][2] + res["n_dataset"]
        report = (wj.study_dir("compare") / "report.md").read_text()
        assert "| integer-coded MDPSO |" in report and "| GNN-aided MDPSO |" in report
    assert checked >= 2, checked  # StopAfter(0), spent at once, and at least one later stop


def test_compare_gives_the_turn_to_the_run_behind(pipeline, tmp_path):
    """With the integer-coded run two iterations ahead (a comparison stopped inside the GNN-aided run's turn,
    then resumed with the turns starting again from the integer-coded run, used to widen the gap), the
    GNN-aided run takes the next turns until the two are level; finished, both equal an uninterrupted run."""
    src, _ = pipeline
    base = _ready_to_compare(src, tmp_path)
    ws = Workspace(dataclasses_replace(SCALES["smoke"], max_iter=4), base.results, base.renders, progress=False)
    cmp = studies.module("compare")
    beta, _ = ws.beta()
    ev = ws.evaluator(beta=beta)
    try:
        cmp._fresh_checkpoint(ws, "integer", beta)
        problem = cmp._problem(ws, "integer", ev)
        for _ in range(2):
            cmp._optimize(ws, "integer", problem, cmp._one_iteration(Budget()))
    finally:
        ev.close()
    seen = []
    for k in range(1, 40):
        res = cmp.run(ws, StopAfter(k))
        iters = (res["runs"].get("integer", {}).get("n_iter", 0), res["runs"].get("gnn", {}).get("n_iter", 0))
        if not seen or iters != seen[-1]:
            seen.append(iters)
        if res["complete"]:
            break
    assert seen[0][0] == 2, seen
    assert all(i == 2 for i, g in seen if g < 2), seen  # no integer-coded turn until the GNN-aided run is level
    assert res["complete"] and seen[-1] == (4, 4), seen


def test_compare_report_says_when_its_store_holds_fewer_missions_than_the_runs_evaluated(pipeline, tmp_path):
    """A store whose latest writes were lost (its -wal side file gone with a machine) while the checkpoints
    were kept: the runs go on from the checkpoints, and the report says the store is short of their missions."""
    src, _ = pipeline
    ws = _ready_to_compare(src, tmp_path)
    n_dataset = SCALES["smoke"].survey_subgraphs * SCALES["smoke"].survey_nodes
    for k in range(2, 30):  # a budget that stops the runs after the integer-coded run's first iteration
        res = studies.module("compare").run(ws, StopAfter(k))
        if res["runs"] and not res["complete"]:
            break
    assert res["runs"] and not res["complete"], res["progress"]
    path = ws.study_dir("compare") / "results.json"
    evaluated = sum(r["n_evals"] for r in res["runs"].values()) - ws.scale.pop * (len(res["runs"]) - 1)
    report = (ws.study_dir("compare") / "report.md").read_text()
    assert res["store_missions"] - n_dataset - res["pending"] >= evaluated  # every mission the runs evaluated
    assert "fewer than the" not in report
    # the part-finished iteration's missions: those stored beyond the data set that no run's cost counts
    cmp = studies.module("compare")
    seen = set().union(*(cmp.Cost.load(cmp.cost_path(ws, n)).seen for n in res["runs"]))
    with Store(ws.store_path) as st:
        keys = [r["key"] for r in st.rows(("key", "created_at"))]
    assert res["pending"] == sum(cmp.key_hash(k) not in seen for k in keys[n_dataset:])
    extra = res["store_missions"] - n_dataset
    assert (f"holds {res['store_missions']} missions, {extra} beyond the data set's {n_dataset} (the comparison's so "
            + (f"far: {extra - res['pending']} of the runs' finished iterations and {res['pending']} of an iteration "
               "not finished yet)" if res["pending"] else "far, all of the runs' finished iterations)")) in report
    # a store short of the finished iterations' missions, with a part-finished one's stored
    path.write_text(json.dumps({**read_json(path), "store_missions": n_dataset + 3, "pending": 2}))
    cmp.report(ws)
    report = (ws.study_dir("compare") / "report.md").read_text()
    assert (f"holds {n_dataset + 3} missions, 3 beyond the data set's {n_dataset} (the comparison's so far: 1 of the "
            "runs' finished iterations and 2 of an iteration not finished yet)") in report
    assert f"That is {evaluated - 1} fewer than the {evaluated} the runs have evaluated:" in report
    # results written before the part-finished iteration was counted: the shortfall is a lower bound
    path.write_text(json.dumps({k: v for k, v in read_json(path).items() if k != "pending"}))
    cmp.report(ws)
    report = (ws.study_dir("compare") / "report.md").read_text()
    assert (f"3 beyond the data set's {n_dataset} (the comparison's so far, a part-finished iteration's "
            "included)") in report
    assert (f"That is {evaluated - 3} fewer than the {evaluated} the runs have evaluated (or more: some of those "
            "stored may be of a part-finished iteration):") in report


def test_reports_say_which_run_has_finished_and_which_goes_on():
    """A run SPEC's stopping rules have ended is named as finished, with its rule; one the budget paused
    is where it stands; the design table's copy of a record (no ``done``) reads the same."""
    from studies.compare import finished, iterations_at, stopped_by

    runs = {"integer": {"n_iter": 58, "stop_reason": "stall_feasible", "done": True},
            "gnn": {"n_iter": 57, "stop_reason": "budget", "done": False}}
    assert iterations_at(runs) == ("integer-coded MDPSO finished at iteration 58 (stall rule, feasible best), "
                                   "GNN-aided MDPSO at iteration 57")
    copy = {n: {k: v for k, v in r.items() if k != "done"} for n, r in runs.items()}
    assert iterations_at(copy) == iterations_at(runs)
    assert finished({"stop_reason": "max_iter"}) and not finished({"stop_reason": "budget"}) and not finished({})
    assert stopped_by("max_iter") == "iteration cap" and stopped_by("something new") == "something new"


def test_report_of_a_comparison_with_one_run_finished_says_the_other_goes_on_alone(pipeline, tmp_path):
    """The finished comparison's records, with the GNN-aided run set back to one the budget paused: both
    reports name the integer-coded run as finished by its rule and the other as still going."""
    import shutil

    src, _ = pipeline
    for d in ("results", "renders"):
        shutil.copytree(src / d, tmp_path / d)
    ws = _ws(tmp_path)
    path = ws.study_dir("compare") / "results.json"
    res = read_json(path)
    assert res["complete"] and res["runs"]["integer"]["done"]
    res["complete"] = False
    res["runs"]["gnn"].update(done=False, stop_reason="budget")
    path.write_text(json.dumps(res))
    studies.module("compare").report(ws)
    report = (ws.study_dir("compare") / "report.md").read_text()
    n_i, n_g = res["runs"]["integer"]["n_iter"], res["runs"]["gnn"]["n_iter"]
    rule = {"stall_feasible": "stall rule, feasible best", "stall_infeasible": "stall rule, infeasible best",
            "max_iter": "iteration cap"}[res["runs"]["integer"]["stop_reason"]]
    assert f"integer-coded MDPSO finished at iteration {n_i} ({rule}), GNN-aided MDPSO at iteration {n_g}" in report
    assert "GNN-aided MDPSO goes on alone" in report and "and are not finished" not in report
    assert "| paused by the wall-clock budget |" in report
    (again,) = studies.rewrite("compare", ws)  # --report-only: the status line again from the records
    status = (f"integer-coded MDPSO: {n_i} iterations ({rule}); GNN-aided MDPSO: {n_g} iterations (paused by the "
              "wall-clock budget)")
    assert again["progress"] == status and status in (ws.study_dir("compare") / "report.md").read_text()
    assert not again["complete"]
    path = ws.study_dir("table") / "results.json"
    table = read_json(path)
    table["compare_complete"] = False
    table["compare"]["gnn"]["stop_reason"] = "budget"
    path.write_text(json.dumps(table))
    studies.module("table").report(ws)
    report = (ws.study_dir("table") / "report.md").read_text()
    where = f"integer-coded MDPSO finished at iteration {n_i} ({rule}), GNN-aided MDPSO at iteration {n_g}."
    assert f"The optimizer comparison has not finished: {where} The optima below" in report
    assert f"Convergence cannot be judged yet, as the comparison has not finished: {where}" in report


def test_prerequisites_and_bad_input_are_named(tmp_path):
    ws = _ws(tmp_path)
    with pytest.raises(DesignError, match="survey"):
        studies.module("training").run(ws, Budget())
    with pytest.raises(DesignError, match="study"):
        studies.module("nonsense")
    with pytest.raises(DesignError, match="budget_minutes"):
        Budget(minutes=-1)
    rc = tnmjx_main(["study", "training", "--scale", "smoke", "--results", str(tmp_path / "r"),
                     "--renders", str(tmp_path / "x"), "--quiet"])
    assert rc == 2
    rc = tnmjx_main(["study", "survey", "--scale", "smoke", "--results", str(tmp_path / "w"), "--workers", "0"])
    assert rc == 2 and not (tmp_path / "w").exists()


def test_study_workers_default_to_the_main_jobs(tmp_path, capsys):
    from studies.common import workspace_from
    from tnmjx.cli import build_parser, main_workers

    args = build_parser().parse_args(["study", "survey", "--results", str(tmp_path)])
    assert workspace_from(args).workers == main_workers()
    args = build_parser().parse_args(["study", "survey", "--results", str(tmp_path), "--workers", "3"])
    assert workspace_from(args).workers == 3
    with pytest.raises(SystemExit) as exc:
        tnmjx_main(["study", "survey", "--results", str(tmp_path / "w"), "--workers", "two"])
    assert exc.value.code == 2 and "--workers: 'two' is neither" in capsys.readouterr().err
    assert not (tmp_path / "w").exists()


def test_reports_without_their_state_are_run_again(pipeline, tmp_path, capsys):
    """A fresh checkout has the quick scale's reports but not its state: what is missing or stale is redone."""
    import shutil

    from studies.common import write_json
    from studies.training import model_path

    src, _ = pipeline
    ws = _ws(tmp_path)
    shutil.copytree(_ws(src).results, ws.results)  # the store comes along: nothing is simulated twice
    shutil.rmtree(ws.state_dir / "gnn")
    for p in ws.state_dir.glob("mdpso_*"):
        p.unlink()
    # training: the report says complete, the checkpoints are gone -> trained again, to the same history
    capsys.readouterr()
    studies.module("training").run(ws, Budget())
    assert model_path(ws).is_file()
    err = capsys.readouterr().err
    assert all(f"lambda_cycle = {lam:g}: its checkpoint is missing; training again" in err
               for lam in ws.scale.lambdas), err
    ref, again = (read_json(w.study_dir("training") / "results.json")["runs"] for w in (_ws(src), ws))
    assert again.keys() == ref.keys()
    for k in ref:
        assert [e["val_edge"] for e in again[k]["history"]] == pytest.approx([e["val_edge"] for e in ref[k]["history"]])
        assert again[k]["dataset_digest"] == ref[k]["dataset_digest"]
    # compare: runs again without checkpoints; a checkpoint of another beta is set aside, not resumed
    assert studies.module("compare").run(ws, Budget())["complete"]
    beta = read_json(ws.state_dir / "beta.json")
    write_json(ws.state_dir / "beta.json", {**beta, "beta": 2.0 * beta["beta"]})
    res = studies.module("compare").run(ws, Budget())
    assert res["complete"] and res["beta"] == 2.0 * beta["beta"]
    assert {p.name for p in ws.state_dir.glob("mdpso_*.stale.npz")} == {"mdpso_integer.stale.npz",
                                                                      "mdpso_gnn.stale.npz"}
    # refine: a refinement of another starting design is redone from the comparison's optimum
    path = ws.study_dir("refine") / "results.json"
    old = read_json(path)
    old["runs"]["gnn"]["design0"] = {**old["runs"]["gnn"]["design0"], "combination": 1}
    write_json(path, old)
    ref_res = studies.module("refine").run(ws, Budget())
    assert ref_res["complete"]
    assert ref_res["runs"]["gnn"]["design0"] == res["runs"]["gnn"]["best_design"]
    # ... and one whose noise scan was taken with another threshold than the scale's is scanned again
    old = read_json(path)
    kept = old["runs"]["gnn"]
    old["runs"]["integer"]["scan"] = {**old["runs"]["integer"]["scan"], "snr": 3.0}
    write_json(path, old)
    ref_res = studies.module("refine").run(ws, Budget())
    assert ref_res["complete"] and ref_res["runs"]["integer"]["scan"]["snr"] == ws.scale.sqp_scan_snr
    assert ref_res["runs"]["gnn"] == kept  # the other refinement, of this scale's scan, is kept as it was


def test_store_throughput_counts_the_spells_of_running():
    from studies.common import store_throughput

    # (committed_at, size, wall_time): run 1 starts at 0 s; a 2-hour pause; run 2 starts at 7350 s, and its
    # last batch of long missions (started at its previous commit, 1705 s long) still belongs to it
    rows = [(100.0, 8, 100.0), (160.0, 4, 120.0), (220.0, 2, 60.0),
            (7400.0, 1, 50.0), (7430.0, 3, 40.0), (9135.0, 4, 1705.0)]
    tp = store_throughput([{"committed_at": c, "size": n, "wall_time": w} for c, n, w in rows])
    assert tp["missions"] == 14 + 8 and tp["running_s"] == 220.0 + 1785.0 and tp["gap_s"] == 600.0
    assert tp["per_min"] == pytest.approx(60 * 22 / 2005)
    assert (tp["last_missions"], tp["last_running_s"]) == (8, 1785.0)
    assert tp["last_per_min"] == pytest.approx(60 * 8 / 1785)
    assert tp["last_busy"] == pytest.approx((50.0 + 40.0 + 1705.0) / 1785.0)  # one worker, mostly busy
    # without wall times a run counts from its first commit, without that batch's missions
    tp = store_throughput([{"committed_at": c, "size": n} for c, n, _ in rows[:3]])
    assert (tp["missions"], tp["running_s"]) == (6, 120.0) and tp["last_busy"] is None
    assert store_throughput([{"committed_at": 5.0, "size": 2}])["per_min"] is None
    assert store_throughput([])["missions"] == 0
    # two local clusters 5 min apart (within gap_s): the second run's workers are new addresses, so it is a
    # run of its own; its second worker's first batch overlaps the first one's and stays in it
    a, b, c, d = (f"tcp://127.0.0.1:{port}" for port in (40001, 40002, 40003, 40004))
    rows = [(100.0, 4, 100.0, a), (130.0, 4, 130.0, b), (220.0, 4, 120.0, a),
            (560.0, 4, 40.0, c), (600.0, 4, 90.0, d), (700.0, 4, 140.0, c)]
    tp = store_throughput([{"committed_at": t, "size": n, "wall_time": w, "worker": k} for t, n, w, k in rows])
    assert (tp["missions"], tp["running_s"]) == (24, 220.0 + 180.0)
    assert (tp["last_missions"], tp["last_running_s"]) == (12, 180.0)
    assert tp["last_busy"] == pytest.approx((40.0 + 90.0 + 140.0) / 180.0)  # two workers, 1.5 busy at once
    # one process's batches (its host name, the same in every run) fall back on the gap alone
    tp = store_throughput([{"committed_at": t, "size": n, "wall_time": w, "worker": "host"} for t, n, w, _ in rows])
    assert (tp["last_missions"], tp["last_running_s"]) == (24, 700.0)


class InterruptAfter(StopAfter):
    """A budget whose ``n+1``-th question raises KeyboardInterrupt: a Ctrl-C between two units of work."""

    def __call__(self) -> bool:
        if super().__call__():
            raise KeyboardInterrupt
        return False


def test_report_only_writes_a_stopped_run_from_what_it_stored(pipeline, tmp_path):
    """A run stopped by a signal writes no report; ``--report-only`` writes it from the store, simulating nothing."""

    src, _ = pipeline
    ws = _ws(tmp_path)
    # survey: a budget-stopped run writes its report; a second run stopped by Ctrl-C stores more and writes none
    first = studies.module("survey").run(ws, Budget(minutes=1e-6))
    assert not first["complete"]
    with pytest.raises(KeyboardInterrupt):
        studies.module("survey").run(ws, InterruptAfter(2))
    with Store(ws.store_path) as st:
        n_stored, n_batches = len(st), len(st.batches())
    assert n_stored > len(first["rows"])  # the interrupted run stored missions its report does not show
    assert len(read_json(ws.study_dir("survey") / "results.json")["rows"]) == len(first["rows"])
    rc = tnmjx_main(["study", "all", "--scale", "smoke", "--report-only", "--results", str(ws.results),
                     "--renders", str(ws.renders), "--quiet", "--workers", "2"])
    assert rc == 0
    res = read_json(ws.study_dir("survey") / "results.json")
    assert not res["complete"] and len(res["rows"]) == n_stored
    assert f"{n_stored} missions in the store" in res["progress"]
    report = (ws.study_dir("survey") / "report.md").read_text()
    assert "did not write this report" in report and f"The {n_stored} missions" in report
    with Store(ws.store_path) as st:  # nothing was simulated
        assert (len(st), len(st.batches())) == (n_stored, n_batches)
    for name in ("training", "compare", "refine", "table"):  # not run: nothing written
        assert not (ws.study_dir(name) / "results.json").exists()
    # a second --report-only changes nothing: the results are up to date with the store
    assert studies.rewrite("survey", ws)[0]["rows"] == res["rows"]

    # compare: stopped by Ctrl-C after some turns; the results of the finished iterations are reported
    ws = _ready_to_compare(src, tmp_path / "cmp")
    with pytest.raises(KeyboardInterrupt):
        studies.module("compare").run(ws, InterruptAfter(6))
    assert not (ws.study_dir("compare") / "report.md").exists()
    path = ws.study_dir("compare") / "results.json"
    kept = read_json(path)
    # written between turns, with the store's figures of then (the interrupted turn's missions not among them)
    with Store(ws.store_path) as st:
        assert 0 < kept["store_missions"] <= len(st) and kept["throughput"]["missions"] > 0
    assert set(kept["steps"]) == set(kept["runs"])
    # as results from before the stall counts were kept: --report-only reads them from the checkpoints
    kept["runs"] = {n: {k: v for k, v in r.items() if k != "stall"} for n, r in kept["runs"].items()}
    path.write_text(json.dumps(kept))
    (res,) = studies.rewrite("compare", ws)
    for name, r in res["runs"].items():
        ck = load_checkpoint(studies.module("compare").checkpoint_path(ws, name))
        assert ck.state.iteration == r["n_iter"] and r["stall"]["count"] == ck.state.stall_count, name
    assert not res["complete"] and res["runs"]
    report = (ws.study_dir("compare") / "report.md").read_text()
    assert "Status: incomplete" in report and "did not write this report" in report
    # the store count and the rate are read again from the store, the interrupted turn's missions included
    with Store(ws.store_path) as st:
        n_stored, n_batches = len(st), len(st.batches())
    assert res["store_missions"] == n_stored and res["throughput"]["missions"] > 0
    assert f"The evaluation store holds {n_stored} missions" in report
    assert f"({res['throughput']['last_per_min']:.2f} missions a minute)" in report
    for name, r in res["runs"].items():
        assert f"{r['n_iter']} iterations" in res["progress"], name
    assert (ws.study_dir("compare") / "convergence.png").is_file()
    with Store(ws.store_path) as st:  # nothing was simulated
        assert (len(st), len(st.batches())) == (n_stored, n_batches)


def test_report_only_rewrites_every_finished_study_from_its_results(pipeline, tmp_path):
    import shutil

    src, _ = pipeline
    ws = _ws(tmp_path)
    shutil.copytree(_ws(src).results, ws.results)
    shutil.copytree(_ws(src).renders, ws.renders)
    before = {n: (ws.study_dir(n) / "report.md").read_text().replace(str(_ws(src).renders), str(ws.renders))
              for n in studies.STUDIES}
    for n in studies.STUDIES:
        (ws.study_dir(n) / "report.md").unlink()
        for p in ws.study_dir(n).glob("*.png"):
            if not p.name.startswith("frame"):
                p.unlink()
    with Store(ws.store_path) as st:
        n_stored = len(st)
    stamps = {n: (ws.study_dir(n) / "results.json").stat().st_mtime_ns for n in studies.STUDIES}
    results = studies.rewrite("all", ws)
    # a finished study's results say the same, so their file is not written again
    assert {n: (ws.study_dir(n) / "results.json").stat().st_mtime_ns for n in studies.STUDIES} == stamps
    assert [r["name"] for r in results] == list(studies.STUDIES) and all(r["complete"] for r in results)
    for n in studies.STUDIES:
        report = (ws.study_dir(n) / "report.md").read_text()
        # the same report, but for the wall-time line: written outside the run, it names the run's wall time
        strip = lambda text: [ln for ln in text.splitlines() if not ln.startswith("Wall time")]  # noqa: E731
        assert strip(report) == strip(before[n]), n
        assert "Wall time of the latest run that worked on these results" in report, n
        for line in report.splitlines():
            if line.startswith("!["):
                assert (ws.study_dir(n) / line[line.index("](") + 2:-1]).is_file(), (n, line)
    with Store(ws.store_path) as st:
        assert len(st) == n_stored


def test_report_only_names_a_finished_comparisons_stop_reasons_in_its_status_line(pipeline, tmp_path):
    """A finished comparison whose status line was written with the optimizer's own stop reasons (as
    results from before the reports named them): ``--report-only`` writes the line again from its
    records, in the reports' words, in its results, its report and the results index."""
    import shutil

    from studies.compare import LABELS, RUNS, stopped_by

    src, _ = pipeline
    ws = _ws(tmp_path)
    shutil.copytree(_ws(src).results, ws.results)
    shutil.copytree(_ws(src).renders, ws.renders)
    path = ws.study_dir("compare") / "results.json"
    res = read_json(path)
    assert res["complete"]
    runs = res["runs"]
    raw = "; ".join(f"{LABELS[n]}: {runs[n]['n_iter']} iterations ({runs[n]['stop_reason']})" for n in RUNS)
    path.write_text(json.dumps({**res, "progress": raw}))
    (again,) = studies.rewrite("compare", ws)
    named = [f"{runs[n]['n_iter']} iterations ({stopped_by(runs[n]['stop_reason'])})" for n in RUNS]
    assert all(stopped_by(runs[n]["stop_reason"]) != runs[n]["stop_reason"] for n in RUNS)
    assert again["complete"] and again["progress"] != raw and all(p in again["progress"] for p in named)
    assert read_json(path)["progress"] == again["progress"]
    assert again["progress"] in (ws.study_dir("compare") / "report.md").read_text()
    index = (ws.results / "README.md").read_text()
    assert again["progress"] in index and raw not in index
    # everything else in the finished results is kept as it was
    assert {k: v for k, v in read_json(path).items() if k != "progress"} == {k: v for k, v in res.items()
                                                                            if k != "progress"}


def test_a_finished_study_run_again_keeps_the_wall_time_of_the_run_that_did_the_work(pipeline, tmp_path, capsys):
    import shutil

    from studies.common import write_json

    src, _ = pipeline
    ws = _ws(tmp_path)
    shutil.copytree(_ws(src).results, ws.results)
    shutil.copytree(_ws(src).renders, ws.renders)
    for name, wall_s in (("survey", 4321.0), ("training", 1234.5)):
        path = ws.study_dir(name) / "results.json"
        write_json(path, {**read_json(path), "wall_s": wall_s})
        res = studies.module(name).run(ws, Budget())  # everything is in the store / the checkpoints
        assert res["complete"] and read_json(path)["wall_s"] == wall_s, name
        report = (ws.study_dir(name) / "report.md").read_text()
        assert f"Wall time of the latest run that worked on these results: {wall_s / 60:.1f} min " in report, name
        assert "Wall time of this run" not in report, name
    # results that differ from the stored ones (here beta, which a run takes from the store's outcomes)
    # were computed by this run: its own wall time is reported
    path = ws.study_dir("survey") / "results.json"
    write_json(path, {**read_json(path), "wall_s": 4321.0, "beta": 99.0})
    res = studies.module("survey").run(ws, Budget())
    assert res["beta"] != 99.0 and res["wall_s"] < 4321.0
    assert "Wall time of this run" in (ws.study_dir("survey") / "report.md").read_text()
    # checkpoints of another data set are trained again, and the run says why
    path = ws.study_dir("training") / "results.json"
    old = read_json(path)
    write_json(path, {**old, "runs": {k: {**r, "dataset_digest": "0" * 64} for k, r in old["runs"].items()}})
    capsys.readouterr()
    res = studies.module("training").run(ws, Budget())
    assert res["complete"] and res["wall_s"] < 1234.5
    assert {r["dataset_digest"] for r in res["runs"].values()} == {r["dataset_digest"] for r in old["runs"].values()}
    assert capsys.readouterr().err.count("the data set differs from the one it was trained on; training again") == 3


def test_compare_stopped_in_its_first_iteration_says_how_much_of_it_is_stored(pipeline, tmp_path):
    import sqlite3

    src, _ = pipeline
    n_dataset = SCALES["smoke"].survey_subgraphs * SCALES["smoke"].survey_nodes
    for k in range(1, 8):  # the first budget that stops the runs inside the initial population's batches
        ws = _ready_to_compare(src, tmp_path / f"cut{k}")
        with sqlite3.connect(ws.store_path) as con:  # the survey's missions stay, the comparison's go
            con.execute("DELETE FROM evaluations WHERE rowid NOT IN "
                        "(SELECT rowid FROM evaluations ORDER BY created_at, rowid LIMIT ?)", (n_dataset,))
            con.execute("DELETE FROM batches WHERE batch_id NOT IN (SELECT batch_id FROM evaluations)")
        res = studies.module("compare").run(ws, StopAfter(k))
        with Store(ws.store_path) as st:
            n = len(st) - n_dataset
        if n > 0:
            break
    assert 0 < n < ws.scale.pop and not res["runs"], (k, n, res["progress"])
    for label in ("integer-coded MDPSO", "GNN-aided MDPSO"):  # the same initial population
        assert (f"{label}: in its first iteration ({n} of the initial population's {ws.scale.pop} missions in the "
                "store)") in res["progress"]
    report = (ws.study_dir("compare") / "report.md").read_text()
    tp = res["throughput"]  # the latest spell of the store: the survey's batches of seconds ago as well
    assert tp["last_missions"] >= n and f"simulated {tp['last_missions']} missions in" in report
    assert f"({tp['last_per_min']:.2f} missions a minute)" in report
    assert f"holds {n_dataset + n} missions, {n} beyond the data set's {n_dataset}" in report
    assert f"the cap of {ws.scale.max_iter} ({ws.scale.max_iter} + {ws.scale.max_iter})" in report
    # resumed, it simulates the rest of the initial population only, and reports iterations
    res = studies.module("compare").run(ws, Budget())
    assert res["complete"] and "first iteration" not in res["progress"]
    with Store(ws.store_path) as st:
        assert sum(b["size"] for b in st.batches()) == len(st)


def test_budget_says_whether_work_would_end_past_it():
    b = Budget(minutes=1.0)
    assert not b.would_overrun(1.0) and b.would_overrun(61.0)
    assert not Budget().would_overrun(1e12)  # no budget: nothing overruns it
