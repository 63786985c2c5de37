"""Tether-net encodings, recommenders, checkpoint/resume and SQP refinement."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from tnmjx.design import Design, catalogue, variables
from tnmjx.errors import DesignError
from tnmjx.optimize import (
    AnalyticEvaluator,
    KeepRecommender,
    MDPSOParams,
    RandomNeighbourRecommender,
    RecommenderEncoding,
    SubgraphRecommender,
    checkpoint_beside,
    load_checkpoint,
    load_psig20,
    minimize,
    mixed_sphere,
    noise_scan,
    psig20_optimum,
    refine,
    refine_design,
    resume,
    tethernet_integer_encoding,
    tethernet_recommender_encoding,
)
from tnmjx.optimize.encodings import normalized_catalogue_features
from tnmjx.optimize.problems import psig20_objective
from tnmjx.optimize.space import Real, Space

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"


class CountingEvaluator:
    """Wraps an evaluator and records batch sizes; optionally raises after a number of calls."""

    def __init__(self, inner, fail_after: int | None = None):
        self.inner, self.fail_after, self.batches = inner, fail_after, []

    def __call__(self, designs):
        if self.fail_after is not None and len(self.batches) >= self.fail_after:
            raise KeyboardInterrupt("simulated interruption")
        assert all(isinstance(d, Design) for d in designs)
        self.batches.append(len(designs))
        return self.inner(designs)


def _small(**kw) -> MDPSOParams:
    return MDPSOParams.constrained(**{"pop_size": 16, "max_iter": 25, **kw})


# ---------------------------------------------------------------------------
# encodings
# ---------------------------------------------------------------------------
def test_both_encodings_share_the_initial_population():
    ev = AnalyticEvaluator()
    a = tethernet_recommender_encoding(ev)
    b = tethernet_integer_encoding(ev)
    xa, ca = a.initial(40, 3, "sobol")
    xb, cb = b.initial(40, 3, "sobol")
    assert xa.shape == (40, 17) and xb.shape == (40, 18)
    np.testing.assert_array_equal(xa, xb[:, :17])
    np.testing.assert_array_equal(ca, xb[:, 17])
    np.testing.assert_array_equal(ca, cb)
    assert set(np.unique(ca)) <= set(range(1, 181)) and len(np.unique(ca)) > 20
    ra = minimize(a, _small(max_iter=1), seed=3, progress=False)
    rb = minimize(b, _small(max_iter=1), seed=3, progress=False)
    ha, hb = ra.history[0], rb.history[0]  # same designs evaluated first (diversity differs: 17 vs 18 coordinates)
    assert (ha.best_f, ha.best_v, ha.n_evals) == (hb.best_f, hb.best_v, hb.n_evals)
    np.testing.assert_array_equal(ra.state.labels, rb.state.labels)


def test_encodings_same_seed_same_result_and_batched_calls():
    reco = RandomNeighbourRecommender(normalized_catalogue_features())
    for make in (lambda e: tethernet_recommender_encoding(e, reco), tethernet_integer_encoding):
        runs = []
        for _ in range(2):
            ev = CountingEvaluator(AnalyticEvaluator())
            r = minimize(make(ev), _small(), seed=9, progress=False)
            runs.append(r)
            assert ev.batches == [16] * r.n_iter  # one batched evaluator call per iteration
        assert [h.key() for h in runs[0].history] == [h.key() for h in runs[1].history]
        assert runs[0].label == runs[1].label and 1 <= runs[0].label <= 180


def test_integer_encoding_discrete_values_feasible():
    enc = tethernet_integer_encoding(AnalyticEvaluator())
    r = minimize(enc, _small(max_iter=15, stall_iters=0), seed=1, progress=False)
    for x in (r.state.x, r.state.pbest_x):
        enc.space.validate(x)
        assert np.all(x[:, 17] == np.round(x[:, 17]))
    assert r.label == int(r.x[17])


def test_recommender_encoding_caches_combinations():
    ev = AnalyticEvaluator()
    enc = tethernet_recommender_encoding(ev, KeepRecommender())
    r = minimize(enc, _small(max_iter=10, stall_iters=0), seed=2, progress=False)
    _, c0 = enc.initial(16, 2, "sobol")
    np.testing.assert_array_equal(r.state.labels, c0)  # the trivial recommender keeps the cache
    # an oracle subgraph recommender (what the GNN approximates) reaches the best combination
    scores = ev.combination_scores()
    oracle = SubgraphRecommender(lambda x, nodes: scores[nodes - 1], normalized_catalogue_features(), n_sn=8, k_near=20)
    enc = tethernet_recommender_encoding(ev, oracle)
    res = [minimize(enc, MDPSOParams.constrained(pop_size=30, max_iter=60), seed=s, progress=False) for s in range(3)]
    f_star, best = ev.optimum
    assert sum(r.label == best for r in res) >= 2
    assert all(r.feasible for r in res)
    # the constrained defaults (gamma_c0 = 2) keep the swarm spread in 17-D; SQP finishes the continuous part
    best_run = min(res, key=lambda r: r.f)
    assert best_run.f < f_star + 0.5
    out = refine_design(ev, Design(tuple(best_run.x), best_run.label))
    assert out.improved and out.f == pytest.approx(f_star, abs=1e-6)


def test_recommenders_return_valid_combinations():
    rng = np.random.default_rng(0)
    feats = normalized_catalogue_features()
    cached = rng.integers(1, 181, 50)
    x = np.zeros((50, 17))
    out = RandomNeighbourRecommender(feats, k=4, p_move=1.0)(x, cached, rng)
    assert np.all((out >= 1) & (out <= 180)) and np.all(out != cached)
    for c, o in zip(cached, out, strict=True):  # a move goes to one of the 4 nearest (ties at the 4th allowed)
        d = np.linalg.norm(feats - feats[c - 1], axis=1)
        d[c - 1] = np.inf
        assert d[o - 1] <= np.sort(d)[3], (c, o)
    kept = RandomNeighbourRecommender(feats, k=4, p_move=0.0)(x, cached, rng)
    np.testing.assert_array_equal(kept, cached)
    np.testing.assert_array_equal(KeepRecommender()(x, cached, rng), cached)


def test_unknown_combination_raises():
    bad = RecommenderEncoding("bad", Space((Real("a", 0, 1),)), 5, lambda x, c: (x[:, 0], 0 * x[:, 0]),
                              lambda x, c, rng: c + 10, False, 1)
    with pytest.raises(DesignError) as exc:
        minimize(bad, MDPSOParams(pop_size=4, max_iter=3), seed=0, progress=False)
    assert exc.value.field == "combination"
    with pytest.raises(DesignError) as exc:
        Design(tuple(variables.LOWER), 181)
    assert exc.value.field == "combination"


def test_psig20_with_subgraph_recommender():
    """GNN-aided MDPSO on psig20 with a perfect node scorer: 10 continuous variables, cached combination.

    Budget: 40 particles x 100 iterations (4000 evaluations) plus SQP; optimum
    by exhaustive search.
    """
    data = load_psig20(DATA)
    f_star, k_star, _ = psig20_optimum(data)
    z = data.z
    fn = lambda x, c: (psig20_objective(z[c], x), np.zeros(len(x)))
    score = lambda xq, nodes: psig20_objective(z[nodes], np.tile(xq, (len(nodes), 1)))
    reco = SubgraphRecommender(score, (z - 1) / 9, n_sn=6, k_near=15, base=0)
    space = Space(tuple(Real(f"x{i}", 1.0, 10.0) for i in range(1, 11)))
    enc = RecommenderEncoding("psig20_reco", space, data.n, fn, reco, False, 0)
    hits = 0
    for s in range(5):
        r = minimize(enc, MDPSOParams.unconstrained(pop_size=40, max_iter=100), seed=s, progress=False)
        ref = refine(lambda x, k=r.label: fn(x, np.full(len(x), k)), r.x, space.lower, space.upper)
        hits += r.label == k_star and ref.f - f_star < 1e-6
    assert hits >= 4


# ---------------------------------------------------------------------------
# checkpoint and resume
# ---------------------------------------------------------------------------
def test_resume_reproduces_uninterrupted_run(tmp_path):
    feats = normalized_catalogue_features()
    make = lambda ev: tethernet_recommender_encoding(ev, RandomNeighbourRecommender(feats, p_move=0.3))
    params = _small(max_iter=30, stall_iters=0)
    full = minimize(make(AnalyticEvaluator()), params, seed=4, progress=False, checkpoint=tmp_path / "full.npz")

    path = checkpoint_beside(tmp_path / "evals.sqlite")
    assert path == tmp_path / "evals.mdpso.ckpt.npz"
    with pytest.raises(KeyboardInterrupt):
        minimize(make(CountingEvaluator(AnalyticEvaluator(), fail_after=12)), params, seed=4, progress=False,
                 checkpoint=path)
    assert load_checkpoint(path).state.iteration == 12
    assert not list(tmp_path.glob("*.tmp"))
    resumed = resume(path, make(AnalyticEvaluator()), progress=False)
    assert [h.key() for h in resumed.history] == [h.key() for h in full.history]
    np.testing.assert_array_equal(resumed.x, full.x)
    np.testing.assert_array_equal(resumed.state.pbest_x, full.state.pbest_x)
    assert resumed.state.rng_state == full.state.rng_state and resumed.label == full.label


def test_resume_analytic_and_checkpoint_is_open_format(tmp_path):
    prob = mixed_sphere()
    params = MDPSOParams(pop_size=12, max_iter=20, stall_iters=0)
    full = minimize(prob, params, seed=1, progress=False)
    part = minimize(prob, params, seed=1, progress=False, max_iter=7, checkpoint=tmp_path / "c.npz")
    assert part.n_iter == 7
    resumed = resume(tmp_path / "c.npz", prob, max_iter=20, progress=False)
    assert [h.key() for h in resumed.history] == [h.key() for h in full.history]
    with np.load(tmp_path / "c.npz", allow_pickle=False) as d:  # no pickles inside
        meta = json.loads(d["meta"].tobytes())
        assert d["x"].shape == (12, 9)
    assert meta["params"]["pop_size"] == 12 and len(meta["history"]) == 20
    assert (tmp_path / "c.npz").stat().st_mode & 0o777 == 0o644  # readable by others, like the store
    assert not list(tmp_path.glob("*.tmp"))  # the temporary file was renamed, not left behind
    other = Space((Real("a", 0, 1),))
    from tnmjx.optimize import AnalyticProblem

    with pytest.raises(DesignError, match="^checkpoint: its search space"):
        resume(tmp_path / "c.npz", AnalyticProblem("mixed_sphere", other, lambda x: x[:, 0]), progress=False)
    with pytest.raises(DesignError, match="^checkpoint: file not found"):
        load_checkpoint(tmp_path / "missing.npz")


# ---------------------------------------------------------------------------
# SQP refinement
# ---------------------------------------------------------------------------
def test_refine_design_improves_with_batched_gradients():
    inner = AnalyticEvaluator()
    ev = CountingEvaluator(inner)
    start = Design(tuple(variables.denormalize(np.full(17, 0.5))), 7)
    out = refine_design(ev, start)
    assert out.improved and out.f < out.f0
    assert out.design.combination == 7
    u = variables.normalize(out.design.vector)
    np.testing.assert_allclose(u, inner.centre, atol=1e-4)
    assert out.f == pytest.approx(inner.combination_scores()[6], abs=1e-7)
    assert 17 in ev.batches and set(ev.batches) <= {1, 17, 18}  # gradients are batches of 17 perturbed designs
    assert np.all(out.design.vector >= variables.LOWER) and np.all(out.design.vector <= variables.UPPER)


def test_refine_reports_no_improvement_at_optimum():
    inner = AnalyticEvaluator()
    best = Design(tuple(variables.denormalize(np.array(inner.centre))), 7)
    out = refine_design(inner, best)
    assert not out.improved and out.design == best and out.f == out.f0


def test_refine_evaluates_the_start_itself():
    """The start is simulated at x0 bit for bit, not at x0 taken to [0, 1] and back (another design)."""
    lower, upper = np.array([0.1, -3.0, 1e-4]), np.array([0.7, 5.0, 2e-3])
    x0 = np.array([0.3, 1.7, 6.1e-4])
    assert not np.array_equal(lower + ((x0 - lower) / (upper - lower)) * (upper - lower), x0)  # a round trip moves it
    seen = []

    def fn(x):
        seen.extend(np.array(x, dtype=float))
        return np.sum((x - 0.5 * (lower + upper)) ** 2 / (upper - lower) ** 2, axis=1), np.zeros(len(x))

    r = refine(fn, x0, lower, upper, maxiter=3)
    assert np.array_equal(seen[0], x0) and r.improved
    none = refine(lambda x: (np.zeros(len(x)), np.zeros(len(x))), x0, lower, upper)  # flat: nothing to gain
    assert not none.improved and np.array_equal(none.x, x0) and none.f == none.f0 == 0.0


def test_refine_respects_bounds():
    fn = lambda x: (np.sum((x - 3.0) ** 2, axis=1), np.zeros(len(x)))  # optimum outside the box
    r = refine(fn, np.array([0.2, 0.5]), np.zeros(2), np.ones(2))
    assert r.improved
    np.testing.assert_allclose(r.x, [1.0, 1.0], atol=1e-8)
    assert np.all((r.x >= 0) & (r.x <= 1))


def rough(sigma: float, centre: float = 0.3):
    """A bowl in [0, 1]^4 plus a roughness of standard deviation ``sigma`` that is a fixed function of the
    point's bits, as a simulated capture's fuel is: any change of the point, however small, draws anew."""

    def fn(x):
        x = np.atleast_2d(np.asarray(x, dtype=float))
        noise = [np.random.default_rng(list(r.view(np.uint32))).standard_normal() for r in x]
        return np.sum((x - centre) ** 2, axis=1) + sigma * np.asarray(noise), np.zeros(len(x))

    return fn


def test_noise_scan_measures_the_roughness_and_picks_a_step_clear_of_it():
    lo, hi, x0 = np.zeros(4), np.ones(4), np.full(4, 0.35)  # a slope of 0.1 a unit along each coordinate
    for sigma in (1e-5, 1e-4):
        sc = noise_scan(rough(sigma), x0, lo, hi, n_dirs=8)
        assert sc.n_evals == 1 + 8 * 7 and sc.f.shape == (8, 7)
        assert sigma / 2 < sc.sigma < 2 * sigma  # 24 draws at steps 1e-6, 1e-5 and 1e-4
        k = list(sc.steps).index(sc.step)
        assert not sc.noise_dominated and sc.change[k] > 10 * sc.sigma >= sc.change[k - 1]  # the smallest clear one
    assert noise_scan(rough(1e-5), x0, lo, hi, n_dirs=8).step < sc.step  # the rougher, the longer the step
    smooth = noise_scan(rough(0.0), x0, lo, hi)
    # no noise: the spread at the small steps is the slope's (below 1e-4 a step of 1e-4), so the first step above
    assert smooth.sigma < 1e-4 and smooth.step == 1e-3
    flat = noise_scan(lambda x: (np.zeros(len(x)), np.zeros(len(x))), x0, lo, hi)
    assert flat.noise_dominated and flat.step == 0.1  # nothing stands clear: the largest


def test_noise_scan_gives_the_start_s_offset_from_its_neighbours_and_stays_in_the_box():
    lo, hi = np.array([0.0, -2.0, 10.0]), np.array([1.0, 2.0, 20.0])
    x0 = np.array([1.0, 0.0, 10.0])  # on an upper and a lower bound
    seen = []

    def fn(x):
        seen.extend(x)
        return np.full(len(x), 5.0), np.zeros(len(x))

    sc = noise_scan(fn, x0, lo, hi, f0=4.0)  # a start that came out low: 1 below its neighbours
    assert sc.bias == 1.0 and sc.sigma == 0.0 and sc.n_evals == 2 * 7 == len(seen)  # the start is not evaluated
    seen = np.array(seen)
    assert np.all((seen >= lo) & (seen <= hi)) and np.all(seen[:, 0] < 1.0) and np.all(seen[:, 2] > 10.0)
    with pytest.raises(DesignError, match="steps"):
        noise_scan(fn, x0, lo, hi, steps=(1e-4, 1e-2), n_dirs=1)  # one sample of the noise only
    with pytest.raises(DesignError, match="steps"):
        noise_scan(fn, x0, lo, hi, steps=(1e-6, 1e-4))  # nothing above the noise steps
    with pytest.raises(DesignError, match="^x0: start outside the bounds"):
        noise_scan(fn, x0 + 1.0, lo, hi)
    with pytest.raises(DesignError, match=r"^x0: wrong shape \(2,\) \(allowed: \(3,\)\)"):
        refine(fn, x0[:2], lo, hi)


def test_refine_at_the_scan_s_step_gains_where_a_tiny_step_measures_only_the_roughness():
    lo, hi, x0 = np.zeros(4), np.ones(4), np.full(4, 0.8)
    fn = rough(1e-5)
    true = lambda x: float(np.sum((np.asarray(x) - 0.3) ** 2))
    sc = noise_scan(fn, x0, lo, hi, n_dirs=4)
    tiny, scanned = (refine(fn, x0, lo, hi, step=h, maxiter=10) for h in (1e-7, sc.step))
    assert scanned.improved and true(scanned.x) < 0.01 * true(x0)
    assert true(scanned.x) < true(tiny.x)


def test_catalogue_size_matches():
    assert tethernet_integer_encoding(AnalyticEvaluator()).space.upper[17] == catalogue.N_COMBINATIONS


def test_stop_callable_ends_run_between_iterations_and_resume_continues(tmp_path):
    prob = mixed_sphere()
    params = MDPSOParams(pop_size=10, max_iter=12, stall_iters=0)
    full = minimize(prob, params, seed=2, progress=False)
    asked = []

    def stop() -> bool:  # spent once 5 iterations are done
        asked.append(1)
        return len(asked) > 5

    part = minimize(prob, params, seed=2, progress=False, checkpoint=tmp_path / "b.npz", stop=stop)
    assert part.stop_reason == "budget" and part.n_iter == 5 and len(part.history) == 5
    assert load_checkpoint(tmp_path / "b.npz").state.iteration == 5
    resumed = resume(tmp_path / "b.npz", prob, progress=False, stop=lambda: False)
    assert resumed.stop_reason == "max_iter"
    assert [h.key() for h in resumed.history] == [h.key() for h in full.history]
