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
