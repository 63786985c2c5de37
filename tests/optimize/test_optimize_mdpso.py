"""MDPSO: mechanics, invariants and behaviour on analytic problems with known optima."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from tnmjx.errors import DesignError
from tnmjx.optimize import (
    MDPSO,
    AnalyticProblem,
    Choice,
    Discrete,
    Integer,
    MDPSOParams,
    Real,
    Space,
    collapsed,
    constrained_sphere,
    diversity,
    initial_population,
    load_psig20,
    minimize,
    mixed_rosenbrock,
    mixed_sphere,
    psig20_optimum,
    psig20_problem,
    refine,
)
from tnmjx.optimize.mdpso import argbest, better
from tnmjx.optimize.problems import psig20_combination_optima, psig20_objective, psig20_solve_combination

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data"
SEEDS = range(5)


def _params(problem, **kw) -> MDPSOParams:
    make = MDPSOParams.constrained if problem.constrained else MDPSOParams.unconstrained
    return make(**kw)


# ---------------------------------------------------------------------------
# params, space, initial population
# ---------------------------------------------------------------------------
def test_defaults_follow_spec():
    p = MDPSOParams()
    assert (p.pop_size, p.max_iter, p.inertia, p.cognitive, p.social) == (100, 200, 0.5, 1.4, 1.4)
    assert (p.gamma_c0, p.gamma_min, p.lambda_h, p.gamma_d0, p.div_iter) == (0.5, 1e-10, 0.25, 0.5, 1)
    c = MDPSOParams.constrained()
    assert (c.gamma_c0, c.gamma_min, c.lambda_h) == (2.0, 1e-5, 0.1)
    assert (p.stall_iters, p.stall_tol) == (15, 1e-5)
    assert MDPSO(mixed_sphere().space, constrained=True).default_params == c


@pytest.mark.parametrize(
    "changes, field",
    [({"pop_size": -3}, "pop_size"), ({"pop_size": 1}, "pop_size"), ({"max_iter": 0}, "max_iter"),
     ({"inertia": -0.1}, "inertia"), ({"gamma_min": 0.0}, "gamma_min"), ({"lambda_h": 1.5}, "lambda_h"),
     ({"sampler": "grid"}, "sampler"), ({"pop_size": 10.5}, "pop_size"), ({"social": float("nan")}, "social")],
)
def test_bad_params_raise(changes, field):
    with pytest.raises(DesignError) as exc:
        MDPSOParams(**changes)
    assert exc.value.field == field


def test_bad_population_raises():
    prob = mixed_sphere()
    opt, params = MDPSO(prob.space), MDPSOParams(pop_size=8)
    x0 = initial_population(prob.space, 8, 0)
    bad = x0.copy()
    bad[2, 0] = 7.0  # x1 out of [-5, 5]
    with pytest.raises(DesignError) as exc:
        opt.init(0, params, x0=bad)
    assert exc.value.field == "x1" and exc.value.allowed == "[-5, 5]"
    bad = x0.copy()
    bad[0, 7] = 1.0  # d must be one of its feasible set
    with pytest.raises(DesignError, match="feasible") as exc:
        opt.init(0, params, x0=bad)
    assert exc.value.field == "d"
    with pytest.raises(DesignError) as exc:
        opt.init(0, params, x0=x0[:, :5])
    assert exc.value.field == "x0"
    with pytest.raises(DesignError, match="^x0: wrong shape"):
        opt.init(0, params, x0=x0[:5])
    state = opt.init(0, params, x0=x0)
    x, state = opt.ask(state, params)
    with pytest.raises(DesignError) as exc:
        opt.tell(state, x, np.zeros(7), None, params)
    assert exc.value.field == "f"
    with pytest.raises(DesignError, match="^v: negative violation"):
        opt.tell(state, x, np.zeros(8), -np.ones(8), params)


def test_space_snapping():
    sp = Space((Real("r", 0, 1), Integer("k", -2, 3), Discrete("d", (3.7, 0.5, 2.0, 1.3, 6.1)), Choice("c", "abc")))
    assert sp.variables[2].feasible == (0.5, 1.3, 2.0, 3.7, 6.1)
    x = np.array([[0.3, 0.49, 2.9, 1.6], [0.7, 2.6, 5.0, 0.4], [1.0, -2.0, 6.1, 2.0]])
    s = sp.snap_nearest(x)
    np.testing.assert_array_equal(s, [[0.3, 0.0, 3.7, 2.0], [0.7, 3.0, 6.1, 0.0], [1.0, -2.0, 6.1, 2.0]])
    lo = sp.snap_bracket(x, 2, np.zeros(3, bool))
    hi = sp.snap_bracket(x, 2, np.ones(3, bool))
    np.testing.assert_array_equal(lo, [2.0, 3.7, 6.1])
    np.testing.assert_array_equal(hi, [3.7, 6.1, 6.1])
    # uniform integer: the bracket is floor(x), floor(x) + 1
    np.testing.assert_array_equal(sp.snap_bracket(x, 1, np.ones(3, bool)), [1.0, 3.0, -1.0])
    assert sp.decode(s[0]) == {"r": 0.3, "k": 0, "d": 3.7, "c": "c"}


def test_initial_population_is_seeded_qmc_inside_bounds():
    prob = mixed_sphere()
    for sampler in ("sobol", "lhs"):
        a = initial_population(prob.space, 50, 3, sampler)
        np.testing.assert_array_equal(a, initial_population(prob.space, 50, 3, sampler))
        assert not np.array_equal(a, initial_population(prob.space, 50, 4, sampler))
        prob.space.validate(a)  # in bounds, discrete feasible
    # a Latin hypercube puts one point in each of the n strata of every continuous variable
    u = (initial_population(prob.space, 50, 3, "lhs")[:, :5] + 5.0) / 10.0
    for j in range(5):
        assert sorted(np.floor(u[:, j] * 50).astype(int)) == list(range(50))


# ---------------------------------------------------------------------------
# comparisons and diversity
# ---------------------------------------------------------------------------
def test_feasibility_first_comparison():
    inf = np.inf
    f_new = np.array([5.0, 1.0, 1.0, 2.0, inf, 3.0])
    v_new = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 1.0])
    f_old = np.array([1.0, 9.0, 2.0, 1.0, 0.0, 3.0])
    v_old = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 1.0])
    got = better(f_new, v_new, f_old, v_old, np.full(6, 0.9))
    np.testing.assert_array_equal(got, [True, False, True, False, False, False])
    assert better(f_new, v_new, f_old, v_old, np.full(6, 0.1))[5]  # exact tie broken by the draw
    rng = np.random.default_rng(0)
    picks = {argbest(np.array([1.0, 0.5, 0.5, 0.5]), np.array([0.0, 0.0, 0.0, 0.1]), rng) for _ in range(50)}
    assert picks == {1, 2}


def test_diversity_measures():
    sp = Space((Real("a", 0, 10), Real("b", 0, 10), Integer("k", 0, 4)))
    params = MDPSOParams(lambda_h=0.25)
    rng = np.random.default_rng(1)
    x = np.column_stack([rng.uniform(0, 10, 40), rng.uniform(0, 10, 40), rng.integers(0, 5, 40)])
    x[0] = [0, 0, 0]
    x[1] = [10, 10, 4]
    g = x[5]
    d = diversity(x, g, sp, params)
    assert d.H == pytest.approx(1.0)
    span = np.ptp(x, axis=0)
    lo = np.clip(g - 0.125 * span, x.min(0), x.max(0) - 0.25 * span)
    n_frac = int(np.all((x >= lo) & (x <= lo + 0.25 * span), axis=1).sum())
    assert d.n_frac == n_frac >= 1
    a = (0.25 * 41 / (n_frac + 1)) ** (1 / 3)
    assert d.a == pytest.approx(a) and d.D_c == pytest.approx(a)
    sigma_c = 1 / np.sqrt(2 * np.log(1e10))
    assert d.gamma_c == pytest.approx(0.5 * np.exp(-(a**2) / (2 * sigma_c**2)))
    assert d.gamma_d[0] == pytest.approx(0.5 * np.exp(-(a**2) / (2 / (2 * np.log(5)))))
    # a collapsed population has no diversity and gets the full diversity term
    tight = diversity(np.tile(g, (40, 1)), g, sp, params)
    assert tight.D_c == 0.0 and tight.gamma_c == pytest.approx(0.5) and tight.gamma_d[0] == pytest.approx(0.5)
    # the box count looks at every particle, not only the last
    assert diversity(np.tile(g, (40, 1)), g, sp, params).n_frac == 40


def test_collapsed_coordinates_never_move_again():
    """A coordinate the swarm has collapsed onto (positions, personal and global bests at one value) with
    zero velocities, or velocities out of the box from its bound, keeps that value for good; one whose
    velocities still carry the particles inward moves on; discrete coordinates are left out."""
    sp = Space((Real("a", 0, 10), Real("b", 0, 10), Real("c", 0, 10), Real("d", 0, 10), Integer("k", 0, 4)))
    opt = MDPSO(sp)
    params = MDPSOParams.constrained(pop_size=12, stall_iters=0)

    def f(x):
        return np.sum((x[:, :4] - 3.0) ** 2, axis=1) + x[:, 4]

    state = opt.init(3, params)
    x, state = opt.ask(state, params)
    state = opt.tell(state, x, f(x), np.zeros(12), params)
    rng = np.random.default_rng(0)
    pos, vel = np.array(state.x), np.array(state.vel)
    pos[:, 0], vel[:, 0] = 10.0, rng.uniform(0.0, 1.0, 12)  # on the upper bound, moving out: frozen
    pos[:, 1], vel[:, 1] = 4.0, 0.0  # inside, at rest: frozen
    pos[:, 2], vel[:, 2] = 0.0, 0.0  # on the lower bound, some particles moving in: not frozen
    vel[::2, 2] = 1.0
    pos[:, 4] = 2  # discrete: never reported
    state = state.replace(x=pos, vel=vel, pbest_x=pos, gbest_x=pos[0])
    got = collapsed(state, sp)
    assert [(c.name, c.value, c.bound, c.frozen) for c in got] == [
        ("a", 10.0, "upper", True), ("b", 4.0, None, True), ("c", 0.0, "lower", False)]
    assert diversity(state.x, state.gbest_x, sp, params).D_c == 0.0
    moved = np.zeros(4, dtype=bool)
    for _ in range(20):
        x, state = opt.ask(state, params)
        moved |= np.any(x[:, :4] != pos[:, :4], axis=0)
        state = opt.tell(state, x, f(x), np.zeros(12), params)
        assert np.all(state.pbest_x[:, :2] == pos[:, :2]) and np.all(state.gbest_x[:2] == pos[0, :2])
        assert state.diversity == 0.0
    assert moved.tolist() == [False, False, True, True]
    assert [c.name for c in collapsed(state, sp) if c.frozen] == ["a", "b"]


# ---------------------------------------------------------------------------
# invariants: bounds, feasibility, NaN, determinism
# ---------------------------------------------------------------------------
def test_bounds_hold_discrete_feasible_nan_never_best():
    prob = mixed_sphere()
    opt = MDPSO(prob.space)
    params = MDPSOParams(pop_size=30, max_iter=60, stall_iters=0, inertia=0.9, cognitive=2.0, social=2.0)
    rng = np.random.default_rng(7)
    state = opt.init(11, params)
    seen_finite = False
    while opt.stop_reason(state, params) is None:
        x, state = opt.ask(state, params)
        prob.space.validate(x)  # raises if out of bounds or an infeasible discrete value
        f, _ = prob(x)
        f[rng.random(len(f)) < 0.3] = np.nan
        f[np.argmin(f)] = np.nan  # the would-be best is always NaN
        seen_finite |= bool(np.isfinite(f).any())
        state = opt.tell(state, x, f, None, params)
        assert np.isfinite(state.gbest_f) or not seen_finite
        assert np.all(np.isfinite(state.pbest_f) | np.isinf(state.pbest_f))
        assert not np.isnan(state.pbest_f).any()
        prob.space.validate(state.pbest_x)
        prob.space.validate(state.gbest_x)
    assert np.isfinite(state.gbest_f)
    assert np.all(np.isfinite([h.best_f for h in state.history[5:]]))


def test_all_nan_population_keeps_inf_best():
    prob = mixed_sphere()
    opt, params = MDPSO(prob.space), MDPSOParams(pop_size=6)
    state = opt.init(0, params)
    x, state = opt.ask(state, params)
    state = opt.tell(state, x, np.full(6, np.nan), None, params)
    assert state.gbest_f == np.inf
    x, state = opt.ask(state, params)
    f, _ = prob(x)
    state = opt.tell(state, x, f, None, params)
    assert state.gbest_f == f.min()


def test_velocity_rules():
    """Bound crossings are shortened onto the bound; discrete velocities equal the move made."""
    prob = mixed_sphere()
    opt = MDPSO(prob.space)
    params = MDPSOParams(pop_size=20, stall_iters=0, inertia=1.0, cognitive=3.0, social=3.0)
    state = opt.init(2, params)
    on_bound = 0
    for _ in range(12):
        x_old = np.array(state.x)
        x, state = opt.ask(state, params)
        np.testing.assert_allclose(x - x_old, state.vel, atol=1e-12)
        on_bound += int(np.sum((x == prob.space.lower) | (x == prob.space.upper)))
        state = opt.tell(state, x, prob(x)[0], None, params)
    assert on_bound > 0


def test_state_is_immutable():
    prob = mixed_sphere()
    opt, params = MDPSO(prob.space), MDPSOParams(pop_size=6)
    state = opt.init(0, params)
    with pytest.raises(ValueError):
        state.x[0, 0] = 1.0
    with pytest.raises(AttributeError):
        state.iteration = 3


def test_same_seed_same_result():
    prob = mixed_sphere()
    params = MDPSOParams(pop_size=20, max_iter=30)
    a = minimize(prob, params, seed=5, progress=False)
    b = minimize(prob, params, seed=5, progress=False)
    c = minimize(prob, params, seed=6, progress=False)
    assert [h.key() for h in a.history] == [h.key() for h in b.history]
    np.testing.assert_array_equal(a.x, b.x)
    assert [h.key() for h in a.history] != [h.key() for h in c.history]


# ---------------------------------------------------------------------------
# stopping rules and history
# ---------------------------------------------------------------------------
def test_stall_stop_feasible():
    prob = AnalyticProblem("flat", Space((Real("a", 0, 1), Integer("k", 0, 3))), lambda x: np.ones(len(x)))
    r = minimize(prob, MDPSOParams(pop_size=10, max_iter=200), seed=0, progress=False)
    assert r.stop_reason == "stall_feasible" and r.n_iter == 16
    assert r.n_evals == 160 and [h.n_evals for h in r.history] == list(range(10, 170, 10))


def test_stall_stop_infeasible():
    space = Space((Real("a", 0, 1), Real("b", 0, 1)))
    prob = AnalyticProblem("never_feasible", space, lambda x: (x[:, 0], 1.0 + 0 * x[:, 1]), constrained=True)
    r = minimize(prob, None, seed=0, progress=False, max_iter=100)
    assert r.stop_reason == "stall_infeasible" and r.n_iter == 16 and not r.feasible


def test_history_fields():
    prob = mixed_sphere()
    r = minimize(prob, MDPSOParams(pop_size=20, max_iter=25, stall_iters=0), seed=0, progress=False)
    h = r.history
    assert len(h) == 25 and [x.iteration for x in h] == list(range(1, 26))
    assert all(a.best_f >= b.best_f for a, b in zip(h, h[1:], strict=False))  # the best never gets worse
    assert all(x.best_v == 0.0 for x in h)
    assert all(x.diversity >= 0 for x in h) and h[-1].diversity < h[0].diversity
    assert all(b.wall_s >= a.wall_s for a, b in zip(h, h[1:], strict=False))
    assert r.stop_reason == "max_iter" and r.f == h[-1].best_f


# ---------------------------------------------------------------------------
# behaviour on problems with known optima
# ---------------------------------------------------------------------------
def test_mixed_sphere_finds_optimum():
    """Budget: 100 particles x 100 iterations = 10^4 evaluations; optimum 0."""
    prob = mixed_sphere()
    res = [minimize(prob, _params(prob, pop_size=100, max_iter=100), seed=s, progress=False) for s in SEEDS]
    gaps = np.array([r.f - prob.f_star for r in res])
    assert np.sum(gaps < 1e-2) >= 4, gaps
    for r in res:
        prob.space.validate(r.x)
        if r.f < 1e-2:
            np.testing.assert_allclose(r.x, prob.x_star, atol=0.1)


def test_mixed_rosenbrock():
    """Budget: 100 particles x 200 iterations (the study's); optimum 0.

    The shifted 4-D Rosenbrock keeps a local minimum (f ~ 3.7) that traps
    some seeds; the categorical and integer choices are right in most runs.
    """
    prob = mixed_rosenbrock()
    res = [minimize(prob, _params(prob, pop_size=100, max_iter=200), seed=s, progress=False) for s in SEEDS]
    gaps = np.array([r.f for r in res])
    assert np.sum(gaps < 1e-2) >= 2, gaps
    assert np.all(gaps < 5.0), gaps
    assert sum(int(r.x[5]) == 1 and int(r.x[4]) == 3 for r in res) >= 4


def test_constrained_problem_reaches_boundary_optimum():
    prob = constrained_sphere()
    res = [minimize(prob, None, seed=s, progress=False, max_iter=100) for s in SEEDS]
    assert all(r.feasible for r in res)
    assert sum(abs(r.f - 0.5) < 1e-3 for r in res) >= 4, [r.f for r in res]


def test_psig20_loader_and_exhaustive_optimum(tmp_path):
    data = load_psig20(DATA)
    assert data.z.shape == (101, 10)
    f_star, k_star, x_star = psig20_optimum(data)
    per = psig20_combination_optima(data)
    assert per.min() == pytest.approx(f_star) and int(np.argmin(per)) == k_star
    assert np.all((x_star >= 1) & (x_star <= 10))
    # Each combination's optimum checked apart from the solver: for fixed z the objective is convex on the
    # box, so KKT there (gradient by central differences of psig20_objective) makes it the global minimum.
    h = 1e-6
    for k, z in enumerate(data.z):
        f_k, x_k = psig20_solve_combination(z)
        assert psig20_objective(z, x_k)[0] == pytest.approx(f_k, rel=1e-12) and f_k == pytest.approx(per[k])
        e = np.eye(10) * h
        g = (psig20_objective(np.tile(z, (10, 1)), x_k + e) - psig20_objective(np.tile(z, (10, 1)), x_k - e)) / (2 * h)
        scale = 1.0 + np.abs(g).max()
        at_lo, at_hi = x_k <= 1 + 1e-9, x_k >= 10 - 1e-9
        free = ~(at_lo | at_hi)
        assert np.all(np.abs(g[free]) < 1e-5 * scale), (k, g[free])
        assert np.all(g[at_lo] > -1e-5 * scale) and np.all(g[at_hi] < 1e-5 * scale), (k, g)
    # and no random point of the box beats the optimum of its best combination
    rng = np.random.default_rng(0)
    pts = rng.uniform(1.0, 10.0, (20000, 10))
    assert psig20_objective(np.tile(data.z[k_star], (len(pts), 1)), pts).min() > f_star
    with pytest.raises(DesignError, match="not found") as exc:
        load_psig20(tmp_path)
    assert exc.value.field == "psig20_data"


def test_psig20_mdpso_plus_sqp():
    """cvxnonsep_psig20 over the 101 combinations (one 101-level categorical, CSV order).

    Budget: 100 particles x 200 iterations (the study's settings), then SQP on
    the best design's continuous variables with its combination frozen, as in
    the study's pipeline.  The true optimum comes from the exhaustive search.
    """
    data = load_psig20(DATA)
    prob = psig20_problem(data)
    lo, hi = prob.space.lower[:10], prob.space.upper[:10]
    gaps, found = [], 0
    for s in SEEDS:
        r = minimize(prob, _params(prob), seed=s, progress=False)
        k = int(r.x[10])
        fn = lambda x, k=k: prob(np.column_stack([x, np.full(len(x), k)]))
        ref = refine(fn, r.x[:10], lo, hi)
        assert ref.f <= r.f + 1e-12
        gaps.append(ref.f - prob.f_star)
        found += k == int(prob.x_star[10])
    gaps = np.array(gaps)
    assert found >= 2 and np.sum(gaps < 1e-6) >= 2, gaps
    assert np.all(gaps / prob.f_star < 0.05), gaps
