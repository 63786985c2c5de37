"""A wall-clock budget (the ``stop`` callable) ends an evaluation between batches, with every batch stored."""

from __future__ import annotations

import pytest
from _evaluate_helpers import SHORT, CountingSimulator

from tnmjx import baseline
from tnmjx.design import Design
from tnmjx.errors import BudgetExhausted
from tnmjx.evaluate import CaptureEvaluator, EvaluateConfig, Store, evaluate


def _designs() -> list[Design]:
    b = baseline().replace(L_ct=1.5)
    # three net shapes: at least three batches
    return [b.replace(combination=c, dx_1=0.1 * i) for i, c in enumerate((1, 1, 2, 2, 3, 3))]


def test_a_lost_sigterm_stops_after_the_next_committed_batch(tmp_path, monkeypatch):
    """A SIGTERM whose raise was lost (tnmjx.command.check_stop) ends the evaluation once a batch is stored."""
    import signal

    from tnmjx import command

    monkeypatch.setattr(command, "_pending", [signal.SIGTERM])
    sim = CountingSimulator()
    with pytest.raises(command.Terminated):
        evaluate(_designs(), config=EvaluateConfig(sim=SHORT, max_batch=2), store=tmp_path / "s.db", simulate_fn=sim)
    assert len(sim.calls) == 1
    with Store(tmp_path / "s.db") as st:
        assert len(st) == len(sim.designs) == 2


def test_stop_raises_after_a_committed_batch_and_rerun_finishes(tmp_path):
    designs = _designs()
    sim = CountingSimulator()
    store = tmp_path / "s.db"
    cfg = EvaluateConfig(sim=SHORT, max_batch=2)
    with pytest.raises(BudgetExhausted, match="missions"):
        evaluate(designs, config=cfg, store=store, simulate_fn=sim, stop=lambda: True)
    n_first = len(sim.designs)
    assert 0 < n_first < len(designs)
    with Store(store) as st:
        assert len(st) == n_first and st.integrity_check() == "ok"
    res = evaluate(designs, config=cfg, store=store, simulate_fn=sim, stop=lambda: False)
    assert len(sim.designs) == len(designs)  # nothing simulated twice
    assert int(res.cached.sum()) == n_first
    with CaptureEvaluator(config=cfg, store=store, simulate_fn=sim, stop=lambda: True) as ev:
        f, v = ev(designs)  # all stored: a spent budget does not stop a lookup
    assert len(f) == len(designs) and len(sim.designs) == len(designs)


def test_a_call_after_the_budget_is_spent_starts_no_batch(tmp_path):
    """Once an evaluator has simulated, a call made after the budget is spent simulates nothing and raises;
    its stored designs still answer.  (The survey asks for its data set a chunk at a time: a chunk asked
    for after the budget must not start a wave of batches.)"""
    designs = _designs()
    first, second = designs[:2], designs[2:]
    sim = CountingSimulator()
    spent = [False]
    cfg = EvaluateConfig(sim=SHORT, max_batch=2)
    with CaptureEvaluator(config=cfg, store=tmp_path / "s.db", simulate_fn=sim, stop=lambda: spent[0]) as ev:
        ev(first)
        assert len(sim.designs) == 2
        spent[0] = True
        with pytest.raises(BudgetExhausted, match="0 of 4 missions"):
            ev(second)
        assert len(sim.designs) == 2 and len(ev.store) == 2
        f, _ = ev(first)  # a lookup
        assert len(f) == 2 and len(sim.designs) == 2


def test_the_first_simulating_call_makes_progress_however_small_the_budget(tmp_path):
    """A budget spent before the first call still lets that call store one batch (every run makes progress);
    the next call starts nothing."""
    designs = _designs()
    sim = CountingSimulator()
    cfg = EvaluateConfig(sim=SHORT, max_batch=2)
    with CaptureEvaluator(config=cfg, store=tmp_path / "s.db", simulate_fn=sim, stop=lambda: True) as ev:
        with pytest.raises(BudgetExhausted, match="after 2 of 6"):
            ev(designs)
        assert len(sim.calls) == 1
        with pytest.raises(BudgetExhausted, match="before this call started"):
            ev(designs)
        assert len(sim.calls) == 1


def test_stop_before_start_asks_the_budget_first(tmp_path):
    sim = CountingSimulator()
    with pytest.raises(BudgetExhausted, match="0 of 6"):
        evaluate(_designs(), config=EvaluateConfig(sim=SHORT, max_batch=2), store=tmp_path / "s.db",
                 simulate_fn=sim, stop=lambda: True, stop_before_start=True)
    assert sim.calls == []
    with Store(tmp_path / "s.db") as st:
        assert len(st) == 0
