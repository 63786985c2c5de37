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


class _Deadline:
    """A stop that never says stop by itself, and says whether a batch of the time it is asked about would
    end past its budget (``overrun``); records what it is asked."""

    def __init__(self, overrun: bool):
        self.overrun, self.asked = overrun, []

    def __call__(self) -> bool:
        return False

    def would_overrun(self, seconds: float) -> bool:
        self.asked.append(seconds)
        return self.overrun


def test_a_batch_that_would_end_past_the_budget_is_not_started(tmp_path):
    """A stop with ``would_overrun`` is asked with the median time of the batches so far before each further
    batch; the first batch, not timed yet, starts whatever it says."""
    import numpy as np

    sim = CountingSimulator()
    stop, times = _Deadline(overrun=True), []
    with pytest.raises(BudgetExhausted, match="after 2 of 6 missions.*more than the budget has left"):
        evaluate(_designs(), config=EvaluateConfig(sim=SHORT, max_batch=2), store=tmp_path / "s.db",
                 simulate_fn=sim, stop=stop, batch_times=times)
    assert len(sim.calls) == 1 and len(times) == 1 and times[0] > 0
    assert stop.asked == [times[0]]
    with Store(tmp_path / "s.db") as st:
        assert len(st) == 2
    # a stop that says it would not overrun lets the rest run, asked with the median of the times so far
    stop = _Deadline(overrun=False)
    res = evaluate(_designs(), config=EvaluateConfig(sim=SHORT, max_batch=2), store=tmp_path / "s.db",
                   simulate_fn=sim, stop=stop, batch_times=times)
    assert len(sim.designs) == 6 and int(res.cached.sum()) == 2 and len(times) == 3
    assert stop.asked == [float(np.median(times[:2]))]  # asked after the 2nd batch; none after the last


def test_an_evaluator_asks_with_the_batch_times_of_all_its_calls(tmp_path):
    """Once its calls have timed batches, a call whose next batch would overrun starts nothing."""
    import numpy as np

    designs = _designs()
    sim = CountingSimulator()
    stop = _Deadline(overrun=False)
    with CaptureEvaluator(config=EvaluateConfig(sim=SHORT, max_batch=2), store=tmp_path / "s.db",
                          simulate_fn=sim, stop=stop) as ev:
        ev(designs[:4])
        assert len(ev.batch_times) == 2 and stop.asked == [ev.batch_times[0]]
        stop.overrun = True
        with pytest.raises(BudgetExhausted, match="0 of 2 missions.*more than the budget has left"):
            ev(designs[4:])
        assert stop.asked[-1] == float(np.median(ev.batch_times)) and len(sim.designs) == 4
        f, _ = ev(designs[:4])  # stored designs still answer
        assert len(f) == 4 and len(sim.designs) == 4


def test_a_plain_stop_callable_is_not_asked_about_overruns(tmp_path):
    """A stop without ``would_overrun`` (any callable) keeps its meaning: only its own answer counts."""
    sim = CountingSimulator()
    times = [1e9]  # a batch as long as this would overrun any budget, but a plain callable cannot say so
    res = evaluate(_designs(), config=EvaluateConfig(sim=SHORT, max_batch=2), store=tmp_path / "s.db",
                   simulate_fn=sim, stop=lambda: False, stop_before_start=True, batch_times=times)
    assert len(sim.designs) == 6 and res.simulated == 6
