"""The evaluator: input order, duplicates simulated once, store reuse, batch planning, the optimizers' protocol."""

import dataclasses

import numpy as np
import pytest
from _evaluate_helpers import SHORT, CountingSimulator, aiming_variants

from tnmjx.design import Design, baseline, catalogue, reference_scenario, variables
from tnmjx.errors import DesignError
from tnmjx.evaluate import (
    CaptureEvaluator,
    EvaluateConfig,
    ShapeModelCache,
    Store,
    design_steps,
    evaluate,
    key_of,
    mission_bytes,
    plan_batches,
)
from tnmjx.optimize.encodings import Evaluator

CFG = EvaluateConfig(sim=SHORT, max_batch=4)


def _random(n, seed=0, combos=(1, 2, 3)):
    rng = np.random.default_rng(seed)
    return [Design(tuple(variables.LOWER + rng.random(17) * (variables.UPPER - variables.LOWER)),
                   int(rng.choice(combos))) for _ in range(n)]


def test_duplicates_are_simulated_once_and_results_keep_input_order(tmp_path):
    sim = CountingSimulator()
    a, b, c = aiming_variants(3)
    designs = [a, b, a, c, b, a, Design(a.x, a.combination, a.bounds_exempt)]
    res = evaluate(designs, config=CFG, store=tmp_path / "s.db", simulate_fn=sim)
    assert sorted(key_of(d, reference_scenario(), SHORT) for d in sim.designs) == sorted(
        key_of(d, reference_scenario(), SHORT) for d in (a, b, c))
    assert res.simulated == 3 and len(res) == 7 and not res.cached.any()
    assert res.keys[0] == res.keys[2] == res.keys[5] == res.keys[6] != res.keys[1]
    expected_fuel = [0.01 + 0.001 * np.abs(np.array(d.x[:12])).sum() for d in designs]
    np.testing.assert_array_equal(res.fuel, expected_fuel)
    np.testing.assert_array_equal(res.objective, res.fuel)  # all succeed: f = fuel
    assert res.row(3)["fuel"] == res.fuel[3] and res.row(3)["failure"] == "none"
    # second call: everything from the store, nothing simulated
    res2 = evaluate(designs[::-1], config=CFG, store=tmp_path / "s.db", simulate_fn=sim)
    assert len(sim.designs) == 3 and res2.simulated == 0 and res2.cached.all()
    np.testing.assert_array_equal(res2.fuel, res.fuel[::-1])


def test_only_missing_designs_are_simulated():
    sim = CountingSimulator()
    designs = aiming_variants(10)
    with Store() as st:
        evaluate(designs[:6], config=CFG, store=st, simulate_fn=sim)
        res = evaluate(designs, config=CFG, store=st, simulate_fn=sim)
    assert [len(c) for c in sim.calls] == [4, 2, 4]
    assert res.cached.tolist() == [True] * 6 + [False] * 4


def test_batches_have_one_shape_one_step_and_power_of_two_sizes():
    designs = _random(40, seed=1, combos=(1, 2, 7, 60))
    cache = ShapeModelCache()
    cfg = EvaluateConfig(sim=SHORT, max_batch=8)
    batches = plan_batches(designs, reference_scenario(), cfg, cache)
    assert sorted(i for b in batches for i in b.items) == list(range(40))
    sc = reference_scenario()
    for b in batches:
        assert len(b.items) in (1, 2, 4, 8)
        assert list(b.items) == sorted(b.items)
        for i in b.items:
            assert designs[i].shape == b.shape
            assert design_steps(cache.get(b.shape, SHORT.model), designs[i], sc, SHORT) == b.n_sub
    assert len(cache) == len({d.shape for d in designs})
    # a memory budget of about two missions caps batches at 2
    one = mission_bytes(cache.get(baseline().shape, SHORT.model), batches[0].n_sub, SHORT)
    assert 1e6 < one < 2e7, "a mission takes a few MB"
    n_sub = design_steps(cache.get(baseline().shape, SHORT.model), baseline(), sc, SHORT)
    tiny = EvaluateConfig(sim=SHORT, max_batch=8,
                          memory_budget=2.5 * mission_bytes(cache.get(baseline().shape, SHORT.model), n_sub, SHORT))
    assert max(len(b.items) for b in plan_batches(aiming_variants(9), sc, tiny, cache)) == 2
    cut = EvaluateConfig(sim=SHORT, max_batch=8, pow2_batches=False)
    assert [len(b.items) for b in plan_batches(aiming_variants(13), sc, cut, cache)] == [8, 5]
    assert [len(b.items) for b in plan_batches(aiming_variants(13), sc, cfg, cache)] == [8, 4, 1]


def test_design_steps_follows_the_simulator():
    """The planner's step count is the one tnmjx.sim uses for the design alone."""
    from tnmjx.model import build_shape
    from tnmjx.sim.mission import prepare_models

    sm = build_shape(baseline().shape)
    for d in (baseline(), *(x for x in _random(12, seed=4) if x.shape == sm.shape)):
        _, _, _, n_sub = prepare_models(sm, [d], reference_scenario(), SHORT.fidelity, SHORT.mission)
        assert design_steps(sm, d, reference_scenario(), SHORT) == n_sub


class _LastLockOpen(CountingSimulator):
    """The fake simulator, with one closing segment left open for designs of L_ct = 1 m (no success)."""

    def __call__(self, shape_model, designs, scenario, sim_config):
        out = super().__call__(shape_model, designs, scenario, sim_config)
        open_ = np.array([d["L_ct"] == 1.0 for d in designs])
        return dataclasses.replace(out, n_locked=np.where(open_, 11, out.n_locked), success=out.success & ~open_)


def test_capture_evaluator_implements_the_optimizer_protocol():
    sim = _LastLockOpen()
    with CaptureEvaluator(config=CFG, simulate_fn=sim) as ev:
        assert isinstance(ev, Evaluator)
        designs = aiming_variants(3) + [baseline().replace(L_net=25.0 - 1e-9, L_ct=1.0)]
        f, v = ev(designs)
        f2, v2 = ev(designs)
    assert f.shape == v.shape == (4,) and f.dtype == v.dtype == np.float64
    np.testing.assert_array_equal(f, f2)
    assert len(sim.designs) == 4
    # the fake's closed form: the first three succeed (I_CQI = L_net / 10 <= 2.5, 12 locks), so f is their
    # fuel 0.01 + 0.001 sum |x_1..x_12| and v = 0; the last has N_L = 11: SPEC section 7's penalty
    # ln((I_CQI - 2.5)^2 + 1) + ln((11 - 12)^2 + 1) + beta, and v = |11 - 12| = 1
    x = np.array([d.x for d in designs])
    np.testing.assert_allclose(f[:3], 0.01 + 0.001 * np.abs(x[:3, :12]).sum(axis=1), rtol=1e-15)
    cqi = 0.1 * designs[3]["L_net"]
    assert f[3] == pytest.approx(np.log((cqi - 2.5) ** 2 + 1.0) + np.log(2.0) + CFG.beta, rel=1e-14)
    np.testing.assert_array_equal(v, [0.0, 0.0, 0.0, 1.0])


def test_config_errors_name_the_field():
    with pytest.raises(DesignError, match="max_batch"):
        EvaluateConfig(max_batch=0)
    with pytest.raises(DesignError, match="workers"):
        EvaluateConfig(workers=1.5)
    with pytest.raises(DesignError, match="memory_budget"):
        EvaluateConfig(memory_budget=-1)
    with pytest.raises(DesignError, match="beta"):
        EvaluateConfig(beta=-1.0)
    with pytest.raises(DesignError, match="scenario"):
        evaluate(aiming_variants(1), scenario="reference", simulate_fn=CountingSimulator())
    assert catalogue.N_COMBINATIONS == 180
